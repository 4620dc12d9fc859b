//! A tour of the library API: load the default hand, scale it to a subject,
//! sweep the index finger and print its fingertip path and the gravity
//! torques that hold it still.
//!
//! `cargo run --release --example index_finger_sweep`

use digitus_model::{Subject, hand, scale_model};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // a 95th-percentile male hand (ANSUR II: HL 210 mm, HB 96 mm)
    let model = scale_model(&hand::default_hand(), Subject::new(0.210, 0.096)?)?;
    let compiled = model.compile()?;
    let s = &compiled.skeleton;
    let index = |name: &str| {
        s.coordinate(name)
            .map(|c| c.index())
            .ok_or(format!("no {name}"))
    };
    let (mcp, pip) = (index("mcp2_flex")?, index("pip2_flex")?);
    let tip = s.landmark("fingertip2").ok_or("no fingertip2")?;
    let zero = vec![0.0; s.n_coordinates()];
    println!(
        "{:>8} {:>8} {:>26} {:>22}",
        "MCP deg", "PIP deg", "fingertip [mm] (x, y, z)", "gravity MCP, PIP [N·mm]"
    );
    for step in 0..=6 {
        let mut q = s.default_q();
        q[mcp] = (15.0 * step as f64).to_radians();
        q[pip] = (12.0 * step as f64).to_radians();
        let poses = s.poses(&q)?;
        let p = s.landmark_position(&poses, tip) * 1e3;
        // torques that hold the posture against gravity (pronated forearm)
        let tau = s.inverse_dynamics_at(&poses, &zero, &zero, &compiled.gravity, &[])?;
        println!(
            "{:>8.0} {:>8.0} {:>8.1} {:>8.1} {:>8.1} {:>10.2} {:>10.2}",
            q[mcp].to_degrees(),
            q[pip].to_degrees(),
            p.x,
            p.y,
            p.z,
            tau[mcp] * 1e3,
            tau[pip] * 1e3
        );
    }
    Ok(())
}
