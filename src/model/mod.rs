//! Learned forward models (Gaussian processes) for model-based policy search.
