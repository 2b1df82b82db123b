//! Shared spectral math: FFT periodograms, smoothing kernels, cross-spectra. Pure functions, no I/O.
