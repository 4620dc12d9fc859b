//! Hill-type muscle-tendon units: a contractile fibre with a parallel
//! passive element, in series with an elastic tendon, at a pennation angle.
//!
//! This crate holds the parameters of the three muscle models hand models
//! use in OpenSim (Millard et al. 2013's `Millard2012EquilibriumMuscle`,
//! Thelen 2003's `Thelen2003Muscle`, Schutte 1993's
//! `Schutte1993Muscle_Deprecated`), with OpenSim 4's defaults, so that an
//! imported model keeps every number its authors set. Inside: SI units
//! (N, m, s, rad); velocities of fibres are in optimal fibre lengths per
//! second, as in OpenSim.

pub mod curves;
mod params;
mod unit;

pub use curves::{DeGrooteCurves, Eval, MillardCurves, MuscleCurves, QuinticBezierCurve};
pub use params::{
    Activation, ActiveForceLength, DeGrooteFregly2016, FiberForceLength, ForceVelocity, HillModel,
    Millard2012, MuscleTendon, Schutte1993, TendonForceLength, Thelen2003,
};
pub use unit::{
    Curves, EQUILIBRIUM_TOLERANCE, FiberState, HillMuscle, MIN_DAMPING, Status, UnitError,
};
