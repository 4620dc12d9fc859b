//! Command-line arguments (clap).

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// digitus: a musculoskeletal model of the human hand.
///
/// Every command works on the embedded default hand unless --model names a
/// model file (.toml: digitus format; .urdf: URDF skeleton). Lengths are in
/// metres in files and JSON, angles in degrees on the command line.
#[derive(Parser, Debug)]
#[command(name = "digitus", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// The command to run.
    #[command(subcommand)]
    pub command: Command,
}

/// Options shared by commands that read a model.
#[derive(Args, Debug, Clone)]
pub struct ModelArg {
    /// Model file (.toml, .urdf, or .osim if it imports completely); the
    /// embedded default hand if omitted.
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
}

/// The commands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Scale a model to a subject's hand length and breadth.
    ///
    /// Segment lengths follow the hand length (seed 003 Table 1 shares),
    /// widths and off-axis offsets the hand breadth; masses and inertias are
    /// recomputed.
    Scale {
        /// Hand length: distal wrist crease to middle fingertip [mm] (100-300).
        #[arg(long, value_name = "MM", allow_negative_numbers = true)]
        hand_length: f64,
        /// Hand breadth across MCP 2-5 [mm] (50-150).
        #[arg(long, value_name = "MM", allow_negative_numbers = true)]
        hand_breadth: f64,
        /// The model.
        #[command(flatten)]
        model: ModelArg,
        /// Write the scaled model here (digitus TOML).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Print the result as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Positions of every segment frame and fingertip at a posture, in the
    /// forearm frame [m].
    Kinematics {
        /// The model.
        #[command(flatten)]
        model: ModelArg,
        /// Set a coordinate: NAME=DEGREES (metres for translational
        /// coordinates); repeatable. Others stay at their defaults.
        #[arg(long = "set", value_name = "COORD=DEG")]
        set: Vec<String>,
        /// Print the result as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Write the model's skeleton as URDF (segments, joints, masses,
    /// inertias, axes, limits).
    ExportUrdf {
        /// The model.
        #[command(flatten)]
        model: ModelArg,
        /// The URDF file to write.
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
        /// Print a summary as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Write the model as an OpenSim 4 model (.osim): bodies, joints,
    /// coordinates, couplers, muscles with their paths, wrap objects and
    /// Hill models, passive forces, gravity, markers; prints the export
    /// report of what OpenSim cannot hold exactly.
    ExportOsim {
        /// The model.
        #[command(flatten)]
        model: ModelArg,
        /// The .osim file to write.
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
        /// Accept an export that cannot hold elements which change the
        /// mechanics (they are listed in the report).
        #[arg(long)]
        allow_partial: bool,
        /// Print the report as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Muscle-tendon length and moment arms over a coordinate sweep: the
    /// analytic moment arm r = −dL/dq and the tendon-excursion moment arm
    /// (An et al. 1983: differences of length over angle), in mm.
    MomentArms {
        /// The model.
        #[command(flatten)]
        model: ModelArg,
        /// Muscle name, e.g. FDP2.
        #[arg(long)]
        muscle: String,
        /// Coordinate to sweep, e.g. mcp2_flex.
        #[arg(long)]
        coordinate: String,
        /// Sweep FROM:TO:STEPS in degrees (metres for translational
        /// coordinates); default: the coordinate's range, 61 steps.
        #[arg(long, value_name = "FROM:TO:STEPS", allow_hyphen_values = true)]
        range: Option<String>,
        /// Hold another coordinate at NAME=DEGREES; repeatable.
        #[arg(long = "set", value_name = "COORD=DEG")]
        set: Vec<String>,
        /// Print the result as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// The state of a muscle-tendon unit at a posture (static equilibrium
    /// of its Hill model), or its curves (`digitus muscle curves`).
    #[command(args_conflicts_with_subcommands = true)]
    Muscle {
        /// `curves`: the normalised force curves.
        #[command(subcommand)]
        command: Option<MuscleCommand>,
        /// The model.
        #[command(flatten)]
        model: ModelArg,
        /// Muscle name, e.g. FDPI.
        #[arg(long)]
        muscle: Option<String>,
        /// Set a coordinate: NAME=DEGREES; repeatable. Others stay at
        /// their defaults.
        #[arg(long = "set", value_name = "COORD=DEG")]
        set: Vec<String>,
        /// Activation 0-1 (0: passive).
        #[arg(long, default_value_t = 0.0)]
        activation: f64,
        /// Print the result as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Fit tendon slack lengths (and optionally other muscle parameters) to
    /// measured passive joint torques (seed 002's method).
    ///
    /// DATA is a CSV: `joint,torque_Nm,<coordinate>_deg,...`, one row per
    /// measurement: the coordinate the torque is about, the torque [N·m]
    /// (positive in the coordinate's positive direction), and the posture
    /// (other coordinates at their defaults). See docs/cli.md.
    FitSlack {
        /// The model.
        #[command(flatten)]
        model: ModelArg,
        /// The torque CSV.
        #[arg(long, value_name = "TORQUES.csv")]
        data: PathBuf,
        /// The muscles to fit, comma-separated.
        #[arg(long, value_delimiter = ',', required = true)]
        muscles: Vec<String>,
        /// Parameters fitted per muscle, comma-separated:
        /// tendon_slack_length (default), max_isometric_force.
        #[arg(long, value_delimiter = ',')]
        parameters: Vec<String>,
        /// Weight w [(N m)²] of the regulariser w·Σ(relative change)².
        #[arg(long, default_value_t = 1e-6)]
        regularisation: f64,
        /// Write the model with the fitted values here (TOML).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Print the result as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Forward-dynamic simulation of a protocol (docs/protocol.md): free,
    /// prescribed and locked coordinates, gravity, mechanism switches.
    ///
    /// Writes the coordinates over time (degrees; OpenSim Storage with
    /// inDegrees=yes) with --out; --json prints {"time_s": [...],
    /// "coordinates": {name: [deg...]}}.
    Simulate {
        /// The model.
        #[command(flatten)]
        model: ModelArg,
        /// The protocol file (TOML).
        #[arg(long, value_name = "FILE")]
        protocol: PathBuf,
        /// Write the trajectories here (.sto or .mot).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Print the result as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Moment-arm validation against cadaver data (docs/validation.md):
    /// the index finger against An et al. 1983, the wrist against Loren et
    /// al. 1996 (seed 003 Table 3), with an HTML report.
    ///
    /// Per cell: model, experimental mean, SD, error, within 1 SD; RMSE
    /// and within-SD count per group beside AnyBody and MyoHand; with
    /// --json {"groups": [{"name", "rmse_mm", "within_sd", "n", "cells":
    /// [{"muscle", "joint", "model_mm", "exp_mm", "sd_mm", "error_mm",
    /// "within_sd"}]}]}.
    Validate {
        /// The model.
        #[command(flatten)]
        model: ModelArg,
        /// Folder of the HTML report (index.html).
        #[arg(long, value_name = "DIR", default_value = "out/validation")]
        out: PathBuf,
        /// Print the result as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Muscle-path tools.
    Path {
        /// The path tool.
        #[command(subcommand)]
        command: PathCommand,
    },
    /// Import an OpenSim model (.osim, format 4): bodies, joints,
    /// coordinates and coordinate couplers; prints the import report of
    /// everything not imported.
    ImportOsim {
        /// The .osim file.
        file: PathBuf,
        /// Write the digitus model here (TOML).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Accept an import that leaves out elements which change the
        /// mechanics (they are listed in the report).
        #[arg(long)]
        allow_partial: bool,
        /// Print the report as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Read a URDF skeleton and write it as a digitus model file.
    ImportUrdf {
        /// The URDF file to read.
        file: PathBuf,
        /// Write the digitus model here (TOML); without it, print a summary.
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Print a summary as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
}

/// `digitus path ...`
#[derive(Subcommand, Debug)]
pub enum PathCommand {
    /// Wrap one path over obstacles given in a JSON file and report its
    /// length and contacts (for debugging wrapping).
    ///
    /// FILE: {"points": [[x,y,z], ...], "obstacles": [OBSTACLE, ...]} in
    /// metres. The path runs through the points in order; an obstacle lies
    /// between the point with index "after" (0-based, default 0) and the
    /// next. OBSTACLE: {"shape":"sphere","center":[..],"radius":r} |
    /// {"shape":"cylinder","center":[..],"axis":[..],"radius":r[,"half_length":h]} |
    /// {"shape":"ellipsoid","center":[..],"axes":[[..],[..],[..]],"semi_axes":[a,b,c]} |
    /// {"shape":"torus","center":[..],"axis":[..],"ring_radius":R,"tube_radius":r,"through":bool} |
    /// {"shape":"ring","center":[..],"axis":[..],"radius":r}, each optionally with "side":[x,y,z]
    /// (a hint point) and "after".
    Probe {
        /// The JSON file.
        file: PathBuf,
        /// Print the result as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
}

/// `digitus muscle ...`
#[derive(Subcommand, Debug)]
pub enum MuscleCommand {
    /// The normalised curves (active and passive fibre force-length,
    /// force-velocity, tendon force-strain) of a muscle, or OpenSim's
    /// default Millard 2012 curves without --muscle, as JSON and SVG plots.
    Curves {
        /// The model.
        #[command(flatten)]
        model: ModelArg,
        /// Muscle name; OpenSim's default Millard curves if omitted.
        #[arg(long)]
        muscle: Option<String>,
        /// Samples per curve.
        #[arg(long, default_value_t = 101)]
        points: usize,
        /// Write one SVG plot per curve into this directory.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Print the curves as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
}
