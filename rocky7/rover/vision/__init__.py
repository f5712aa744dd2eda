"""Rocky 7's onboard stereo obstacle detection (paper section 4.4, Fig. 8), one module per stage.

    rectify   -> undistort + rectify both images with the CALIBRATED camera model
    pyramid   -> low-resolution image pyramid (cv2.pyrDown)
    bandpass  -> difference-of-Gaussians band-pass filter
    match     -> integer disparity by SAD correlation over a window (running sums over rows and columns,
                 one fused numba kernel, match_kernel.py)
    confidence-> left-right consistency, texture and uniqueness tests
    subpixel  -> parabola fit for the confident pixels
    triangulate -> 3-D points in the rover (direction-of-travel) frame
    elevation -> elevation map on a grid in that frame (NaN unknown)
    hazards   -> steps a wheel cannot climb, high-centering
    classify  -> fuzzy left / centre / right ObstacleClassification (unknown never reads as clear)
    pipeline  -> StereoPipeline: all of the above, images in, classification out
    middlebury-> the Middlebury 2003 pairs and bad-pixel rates (evaluation, not onboard)
    buffers   -> memory the stages reuse between calls (no page faults of fresh arrays)

Each stage is a plain function on arrays and can be tested alone.  The onboard code
reads only the images and the calibrated model file, never the terrain or the
renderer's true cameras.
"""
