//! Compare a model with measurements, find the physical effect it lacks,
//! add it and watch the error fall (issue 8).
//!
//! * [`measure`]: measurement sets (a TOML manifest and long-format CSV
//!   observations; docs/measurements.md).
//! * [`mechanisms`]: the library of mechanisms a model can have.
//! * [`predict`]: predictions split into the mechanisms' contributions.
//! * [`score`]: the statistics: score (Lagrange multiplier) tests of
//!   candidate parameters orthogonal to the fitted ones, multiplicity
//!   correction, collinearity, the noise model.
//! * [`diagnose`]: fit, screen, confirm.
//! * [`addition`]: add a mechanism, fit it with confidence intervals,
//!   write the fitted model.
//! * [`amplitudes`]: mechanism amplitudes written into a model.
//! * [`series`]: joint-angle time series predicted by forward dynamics.
//! * [`synth`]: measurement sets from a truth with a hidden mechanism.

pub mod addition;
pub mod amplitudes;
pub mod compare;
pub mod diagnose;
pub mod measure;
pub mod mechanisms;
pub mod predict;
pub mod score;
pub mod series;
pub mod study;
pub mod synth;
