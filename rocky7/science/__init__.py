"""Science instruments of Rocky 7: the spectral library, the spectrometer model and spectral matching.

These are pure models (no matplotlib, no terrain access): the world hands the spectrometer the true
material under the spot (a :class:`~rocky7.science.spectrometer.Target`); the matcher sees only the
calibrated spectrum.  A reading, end to end::

    lib = library.load_library()                       # shipped rocky7/data/spectra/library.npz
    sp = spectrometer.Spectrometer(lib)                # SpectrometerConfig(snr=250, ...) by default
    sol = arm.inverse_kinematics(goal, approach, pose)  # rocky7.rover.arm (goal from spectrometer_goal)
    tool = arm.forward_kinematics(sol.pose, sol.joints)
    scoops, cal = spectrometer.calibration_sequence(sp, scoops, sun_dir, tool.approach, t, rng)
    spot = spectrometer.spot_on_plane(tool.tool, tool.approach, surface_point, surface_normal)
    target = spectrometer.Target({"basalt": 1.0}, dust_coating=terrain.settings.dust_coating, normal=...)
    reading = sp.measure(scoops, cal, target, sun_dir, t, rng, spot=spot)
    match = matching.Matcher(lib).match(reading.reflectance)   # name, score, confidence, ranked, dust
"""
