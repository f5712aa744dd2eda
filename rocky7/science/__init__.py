"""Science instruments of Rocky 7: the spectral library, the spectrometer model and spectral matching.

These are pure models (no matplotlib, no terrain access): the spectrometer is handed the
target's true material by the world; the matcher sees only the calibrated spectrum.
"""
