//! Weaken the right leg in a captured walk and write the limp as a `.glb` for Blender.
//!
//!     cargo run --release --example weaken_leg -- [CLIP.bvh|walk] [OUT.glb]
//!
//! The clip (a CMU-layout BVH, or the embedded `walk`) is mapped onto gait2392, its first
//! 1.6 s made feasible for the body as it is, then transformed for a right leg at a fifth of
//! its strength.

use sinew::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let clip = args.next().unwrap_or_else(|| "walk".into());
    let out = std::path::PathBuf::from(args.next().unwrap_or_else(|| "limp.glb".into()));

    let base = sinew::gait2392();
    let opened = open_motion(&clip, &base, "gait2392", &OpenOptions::default())?;
    let window = sinew::input::crop(&opened.motion, 0.0, opened.motion.duration.min(1.6))?;

    let mut weak = Conditions::default();
    weak.strength.push(("right_leg".into(), 0.2));
    let result = transform(&opened.spec, &window, &weak, &TransformOptions::default(), &mut |_| Control::Continue)?;
    for pass in &result.report.passes {
        println!("{}: J {:.3e} -> {:.3e} ({:?})", pass.name, pass.before.j, pass.after.j, pass.status);
    }

    let export = Export {
        model: &result.model,
        motion: &result.motion,
        name: "limp",
        rate: 60.0, // Hz
        provenance: None,
        rig: None,
    };
    export_motion(&out, &export)?;
    println!("-> {}", out.display());
    Ok(())
}
