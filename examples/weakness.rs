//! Issue 15's gait signatures of weakness, as a Markdown table for `docs/validation.md`: a walk
//! made feasible once, then transformed for an unweakened body (the control, with the same
//! settings) and for four weaknesses of the right leg, each measured from the output motion
//! (foot heights and speeds, as a biomechanist would) against the control.
//!
//!     cargo run --release --example weakness [-- [CLIP] [--window=T0,T1] [--effort=E]
//!         [--style=W] [--tempo=W] [--contact-edge=S] [--reserve=K] [CASE ...]]
//!
//! `CLIP` is the embedded `walk` (default) or a BVH/.mot file; CASE is `leg`, `abductors`,
//! `dorsiflexors` or `plantarflexors`. The options set [`Conditions::effort_weight`],
//! [`Conditions::style_weight`], the tempo weight and [`TransformOptions::contact_edge`];
//! `--reserve=K` (a diagnostic) makes every term but the per-frame problem K times lighter in
//! the passes after the first, as if residuals and effort weighed K times more. With
//! `WEAKNESS_TRACE=1` each run prints its right ankle angle and residual per frame, with the
//! contact plan. The residual's worst coordinates, spans and terms go to standard error.

use sinew::prelude::*;
use sinew::transform::{PassReport, Signature};

/// One weakness: its key, the strength it sets and the signature the literature reports.
struct Case {
    key: &'static str,
    strength: &'static [(&'static str, f64)],
}

const CASES: [Case; 4] = [
    Case { key: "leg", strength: &[("right_leg", 0.2)] },
    Case { key: "abductors", strength: &[("hip_abductors_r", 0.1)] },
    Case { key: "dorsiflexors", strength: &[("dorsiflexors_r", 0.05)] },
    Case { key: "plantarflexors", strength: &[("plantarflexors_r", 0.2)] },
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |name: &str| -> Option<f64> {
        args.iter().find_map(|a| a.strip_prefix(&format!("--{name}="))).map(|v| v.parse().expect("a number"))
    };
    let window: Vec<f64> = args
        .iter()
        .find_map(|a| a.strip_prefix("--window="))
        .map_or_else(|| vec![0.0, 1.6], |w| w.split(',').map(|x| x.parse().expect("T0,T1")).collect());
    let words: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let clip = words.first().filter(|w| !CASES.iter().any(|c| c.key == w.as_str())).map_or("walk", |w| w.as_str());
    let wanted: Vec<&str> = words.iter().map(|w| w.as_str()).filter(|w| CASES.iter().any(|c| c.key == *w)).collect();

    let base = sinew::gait2392();
    let opened = open_motion(clip, &base, "gait2392", &OpenOptions::default())?;
    let window = sinew::input::crop(&opened.motion, window[0], window[1].min(opened.motion.duration))?;
    let mut options = TransformOptions::default();
    if let Some(w) = value("tempo") {
        options.weights.tempo = w;
    }
    if let Some(e) = value("contact-edge") {
        options.contact_edge = e;
    }
    let settings = Conditions { effort_weight: value("effort"), style_weight: value("style"), ..Conditions::default() };

    // The capture made feasible for the unchanged body; every case starts from it.
    let first = transform(&opened.spec, &window, &Conditions::default(), &options, &mut |_| Control::Continue)?;
    let pass = &first.report.passes[0];
    eprintln!(
        "first pass: {:?} in {} iterations, {:.1} s, residual RMS {:.2}",
        pass.status, pass.iterations, pass.seconds, pass.residual.rms
    );
    let mut second = options.clone();
    second.skip_first_pass = true;
    // `--reserve=K`: every term but the per-frame problem's K times lighter in the passes
    // after the first (as if the residual and the effort weighed K times more).
    if let Some(k) = value("reserve") {
        let w = &mut second.weights;
        for x in [&mut w.plant, &mut w.slide, &mut w.ground, &mut w.limits, &mut w.tempo, &mut w.boundary] {
            *x /= k;
        }
    }
    let run = |strength: &[(&str, f64)]| -> Result<(PassReport, Signature), Box<dyn std::error::Error>> {
        let cond =
            Conditions { strength: strength.iter().map(|(g, f)| ((*g).to_string(), *f)).collect(), ..settings.clone() };
        let r = transform(&opened.spec, &first.motion, &cond, &second, &mut |_| Control::Continue)?;
        let pass = r.report.last().cloned().ok_or("no pass")?;
        if std::env::var_os("WEAKNESS_TRACE").is_some() {
            let ankle = r.model.coordinate_id("ankle_angle_r").map_or(0, |c| c.index());
            for (i, t) in r.frames.time.iter().enumerate() {
                let plan: String = r.frames.plan[i].iter().map(|&p| if p { '#' } else { '.' }).collect();
                eprintln!(
                    "{t:.3} {plan} ankle_r q {:7.2} deg residual {:7.3}",
                    r.frames.q[i][ankle].to_degrees(),
                    r.frames.residuals[i][ankle]
                );
            }
        }
        let sig = pass.signature;
        Ok((pass, sig))
    };
    let (control, c) = run(&[])?;
    println!(
        "effort {}, style {}, tempo {}, contact edge {} s; clip {clip}, a {:.2} s window",
        settings.effort(),
        settings.style(),
        options.weights.tempo,
        options.contact_edge,
        window.duration
    );
    println!();
    println!(
        "| case | status (its) | residual RMS | stance R − L | speed [m/s] | pelvic list range [deg] | trunk lateral range [deg] | R ankle in swing [deg] | R knee swing peak [deg] | R peak plantarflexion [deg] |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let deg = f64::to_degrees;
    let row = |name: &str, p: &PassReport, s: &Signature| {
        println!(
            "| {name} | {:?} ({}) | {:.2} | {:.3} | {:.3} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |",
            p.status,
            p.iterations,
            p.residual.rms,
            s.stance_fraction[0] - s.stance_fraction[1],
            s.speed(),
            deg(s.pelvis_list_range),
            deg(s.trunk_lateral_range),
            deg(s.ankle_swing_mean[0]),
            deg(s.knee_flexion_swing_peak[0]),
            deg(s.plantarflexion_peak[0]),
        );
    };
    let worst = |name: &str, p: &PassReport| {
        let w: Vec<String> = p.residual.worst_coordinates.iter().take(3).map(|(c, r)| format!("{c} {r:.2}")).collect();
        eprintln!(
            "{name}: residual RMS by coordinate {}; spans {:?}; terms after {:?}",
            w.join(", "),
            p.residual.spans,
            p.after
        );
    };
    row("first pass", pass, &pass.signature);
    row("control (unweakened)", &control, &c);
    worst("control", &control);
    let mut verdicts = Vec::new();
    for case in CASES.iter().filter(|c| wanted.is_empty() || wanted.contains(&c.key)) {
        let (p, s) = run(case.strength)?;
        row(case.key, &p, &s);
        worst(case.key, &p);
        let stance = (s.stance_fraction[0] - s.stance_fraction[1]) - (c.stance_fraction[0] - c.stance_fraction[1]);
        let verdict = match case.key {
            "leg" => format!(
                "right leg x0.2: stance R-L {stance:+.3} (target <= -0.03), speed {:+.1} % (target <= -5 %)",
                100.0 * (s.speed() / c.speed() - 1.0)
            ),
            "abductors" => format!(
                "hip abductors x0.1: pelvic list range {:+.1} deg, trunk lateral range {:+.1} deg (target >= +3 deg)",
                deg(s.pelvis_list_range - c.pelvis_list_range),
                deg(s.trunk_lateral_range - c.trunk_lateral_range)
            ),
            "dorsiflexors" => format!(
                "dorsiflexors x0.05: ankle in swing {:+.1} deg (target <= -5), swing knee peak {:+.1} deg (target >= +5)",
                deg(s.ankle_swing_mean[0] - c.ankle_swing_mean[0]),
                deg(s.knee_flexion_swing_peak[0] - c.knee_flexion_swing_peak[0])
            ),
            _ => format!(
                "plantarflexors x0.2: peak plantarflexion {:+.1} deg (target <= -5)",
                deg(s.plantarflexion_peak[0] - c.plantarflexion_peak[0])
            ),
        };
        verdicts.push(verdict);
    }
    println!();
    for v in verdicts {
        println!("- {v}");
    }
    Ok(())
}
