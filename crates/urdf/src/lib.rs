//! URDF import and export (in progress).
