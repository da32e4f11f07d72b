//! The panels: each takes the read-only [`ViewCtx`] and returns [`Command`]s.

use egui::{Color32, RichText, Sense};
use egui_plot::{Legend, Line, Plot, Points};

use crate::command::{Command, ViewCtx};
use crate::data::ExportKind;
use crate::render::{ViewportCallback, uniforms};
use crate::scene::activation_color;
use crate::settings::{GhostMode, Playback};

/// The whole window: top bar, conditions (left), plots (right), timeline (bottom), viewport.
pub fn app_ui(ui: &mut egui::Ui, ctx: &ViewCtx<'_>) -> Vec<Command> {
    let mut out = Vec::new();
    egui::Panel::top("sinew-top").show(ui, |ui| out.extend(file_ui(ui, ctx)));
    egui::Panel::left("sinew-conditions").default_size(270.0).resizable(true).show(ui, |ui| {
        egui::ScrollArea::vertical().show(ui, |ui| out.extend(conditions_ui(ui, ctx)));
    });
    egui::Panel::right("sinew-plots").default_size(330.0).resizable(true).show(ui, |ui| {
        egui::ScrollArea::vertical().show(ui, |ui| out.extend(plots_ui(ui, ctx)));
    });
    egui::Panel::bottom("sinew-timeline").show(ui, |ui| out.extend(timeline_ui(ui, ctx)));
    egui::CentralPanel::default().show(ui, |ui| out.extend(viewport_ui(ui, ctx)));
    out.extend(notifications_ui(ui.ctx(), ctx));
    out.extend(crate::file_dialog::dialog_ui(ui.ctx(), ctx));
    out.extend(discard_prompt(ui.ctx(), ctx));
    out
}

/// The error messages, over the 3D view's lower right corner: they never move the layout.
fn notifications_ui(egui_ctx: &egui::Context, ctx: &ViewCtx<'_>) -> Vec<Command> {
    let mut out = Vec::new();
    if ctx.state.errors.is_empty() {
        return out;
    }
    egui::Area::new(egui::Id::unique("sinew-notifications"))
        .anchor(egui::Align2::RIGHT_BOTTOM, [-350.0, -60.0])
        .order(egui::Order::Foreground)
        .show(egui_ctx, |ui| {
            egui::Frame::popup(ui.style()).show(ui, |ui| {
                ui.set_max_width(420.0);
                for e in &ctx.state.errors {
                    ui.label(RichText::new(format!("Error: {e}")).color(Color32::from_rgb(255, 110, 100)));
                }
                if ui.button("Dismiss").clicked() {
                    out.push(Command::DismissErrors);
                }
            });
        });
    out
}

/// Asks before an open or a session load discards a result that was not exported.
fn discard_prompt(egui_ctx: &egui::Context, ctx: &ViewCtx<'_>) -> Vec<Command> {
    let mut out = Vec::new();
    let Some(pending) = &ctx.state.pending_discard else { return out };
    let what = match pending {
        crate::state::PendingOpen::Open(name) => format!("Opening `{name}`"),
        crate::state::PendingOpen::LoadSession(p) => format!("Loading the session {}", p.display()),
    };
    let r = egui::Modal::new(egui::Id::unique("sinew-discard")).show(egui_ctx, |ui| {
        ui.heading("Discard the result?");
        ui.label(format!("{what} replaces the transformed motion, which has not been exported."));
        ui.horizontal(|ui| {
            if ui.button("Discard and open").clicked() {
                out.push(Command::Discard(true));
            }
            if ui.button("Keep the result").clicked() {
                out.push(Command::Discard(false));
            }
        });
    });
    if r.should_close() && out.is_empty() {
        out.push(Command::Discard(false));
    }
    out
}

/// A text field whose content lives in egui's temporary memory under `id`; also whether Enter
/// was pressed in it this frame.
fn path_field(ui: &mut egui::Ui, label: &str, default: &str, width: f32) -> (String, bool) {
    let id = ui.scope_id().with(label);
    let mut text: String = ui.data_mut(|d| d.get_temp_mut_or_insert_with(id, || default.to_owned()).clone());
    let l = ui.label(label);
    let r = ui.add(egui::TextEdit::singleline(&mut text).desired_width(width)).labelled_by(l.id);
    let entered = r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
    ui.data_mut(|d| d.insert_temp(id, text.clone()));
    (text, entered)
}

/// Open a file, status line, error messages.
pub fn file_ui(ui: &mut egui::Ui, ctx: &ViewCtx<'_>) -> Vec<Command> {
    let mut out = Vec::new();
    ui.horizontal(|ui| {
        ui.strong("Sinew");
        ui.separator();
        let (path, entered) = path_field(ui, "Path", "", 320.0);
        if ui.button("Open").on_hover_text("A motion (.json, .bvh, .mot/.sto, walk, kick_front, kick_side, walk_fullbody, kick_front_fullbody) or a model (.osim, .json, gait2392, fullbody); or drop a file on the window; Enter opens too").clicked() || entered {
            out.push(Command::Open(path));
        }
        if ui.button("Browse…").on_hover_text("Choose a file in a folder (Ctrl+O)").clicked() {
            out.push(Command::Browse(Some(crate::file_dialog::start_dir(&ctx.state.motion_name))));
        }
        ui.separator();
        if let Some(input) = &ctx.state.input {
            ui.label(format!("{} on {}", input.name(), input.model_name));
        }
        ui.separator();
        ui.label(&ctx.state.status);
    });
    out
}

/// Conditions, Transform/Cancel with progress, optimizer settings, export and sessions.
pub fn conditions_ui(ui: &mut egui::Ui, ctx: &ViewCtx<'_>) -> Vec<Command> {
    let mut out = Vec::new();
    let released = condition_sliders(ui, ctx, &mut out);
    ui.separator();
    job_ui(ui, ctx, released, &mut out);
    optimizer_ui(ui, ctx, &mut out);
    export_ui(ui, ctx, &mut out);
    out
}

/// The conditions' sliders (strength, gravity, height, repetitions, band); returns whether a
/// slider was released this frame.
fn condition_sliders(ui: &mut egui::Ui, ctx: &ViewCtx<'_>, out: &mut Vec<Command>) -> bool {
    let mut c = ctx.settings.conditions.clone();
    let mut released = false;
    ui.heading("Conditions");
    ui.label("Strength (1 = unchanged)");
    let model = ctx.state.input_track.as_ref().map(|t| &t.model);
    for (name, f) in &mut c.strength {
        // A group the opened model lacks (the arms of gait2392) is left out, unless it is set.
        if model.is_some_and(|m| m.group(name).is_none()) && (*f - 1.0).abs() < 1e-9 {
            continue;
        }
        let r = ui.add(egui::Slider::new(f, 0.0..=2.0).text(name.as_str()));
        released |= r.drag_stopped();
    }
    ui.separator();
    let r = ui.add(egui::Slider::new(&mut c.tilt_deg, -45.0..=45.0).suffix("°").text("gravity tilt"));
    released |= r.drag_stopped();
    let r = ui.add(egui::Slider::new(&mut c.height_factor, 0.7..=1.3).text("body height"));
    released |= r.drag_stopped();
    ui.checkbox(&mut c.repetitions_on, "repetitions with fatigue");
    ui.add_enabled_ui(c.repetitions_on, |ui| {
        released |= ui.add(egui::Slider::new(&mut c.repetitions, 1..=100).text("repetitions")).drag_stopped();
        released |= ui
            .add(egui::Slider::new(&mut c.fatigability, 0.1..=50.0).logarithmic(true).text("fatigability"))
            .drag_stopped();
        egui::ComboBox::from_label("fatigue model")
            .selected_text(match c.fatigue_model {
                sinew::model::fatigue::FatigueModel::ThreeCompartment => "three-compartment",
                sinew::model::fatigue::FatigueModel::Ph => "pH",
            })
            .show_ui(ui, |ui| {
                ui.selectable_value(
                    &mut c.fatigue_model,
                    sinew::model::fatigue::FatigueModel::ThreeCompartment,
                    "three-compartment",
                );
                ui.selectable_value(&mut c.fatigue_model, sinew::model::fatigue::FatigueModel::Ph, "pH");
            });
    });
    ui.checkbox(&mut c.band_on, "elastic band (pelvis, pulling back)");
    ui.add_enabled_ui(c.band_on, |ui| {
        released |= ui
            .add(egui::Slider::new(&mut c.band_stiffness, 10.0..=1000.0).suffix(" N/m").text("band stiffness"))
            .drag_stopped();
    });
    ui.label("The changed body's preference");
    released |= ui
        .add(egui::Slider::new(&mut c.effort_weight, 0.1..=100.0).logarithmic(true).text("effort (spare muscles)"))
        .drag_stopped();
    released |= ui
        .add(egui::Slider::new(&mut c.style_weight, 20.0..=20000.0).logarithmic(true).text("style (keep the capture)"))
        .drag_stopped();
    ui.horizontal(|ui| {
        if ui.button("Reset conditions").clicked() {
            c = crate::settings::ConditionsUi::default();
        }
        let undo =
            ui.add_enabled(!ctx.state.undo.is_empty() || ctx.state.edit_base.is_some(), egui::Button::new("Undo"));
        if undo.on_hover_text("The conditions before the last change (Ctrl+Z)").clicked() {
            out.push(Command::Undo);
        }
        let redo = ui.add_enabled(!ctx.state.redo.is_empty(), egui::Button::new("Redo"));
        if redo.on_hover_text("Ctrl+Shift+Z or Ctrl+Y").clicked() {
            out.push(Command::Redo);
        }
    });
    if c != ctx.settings.conditions {
        out.push(Command::SetConditions(c));
    }
    released
}

/// Transform and Cancel (a released slider re-runs when asked), the progress of the running
/// job or the passes of the last result.
fn job_ui(ui: &mut egui::Ui, ctx: &ViewCtx<'_>, released: bool, out: &mut Vec<Command>) {
    ui.horizontal(|ui| {
        if ui.add_enabled(!ctx.state.busy(), egui::Button::new("Transform")).clicked() {
            out.push(Command::Transform);
        }
        if ui.add_enabled(ctx.state.busy(), egui::Button::new("Cancel")).clicked() {
            out.push(Command::Cancel);
        }
        // Going on makes sense for one pass; repetitions depend on each other's fatigue.
        let single =
            ctx.state.result.as_ref().is_some_and(|r| r.conditions.repetitions.as_ref().is_none_or(|x| x.count <= 1));
        let keep = ui
            .add_enabled(!ctx.state.busy() && single, egui::Button::new("Keep optimizing"))
            .on_hover_text("go on from the result's last iterate, with its conditions, for another iteration budget")
            .on_disabled_hover_text("needs a result of one pass (not repetitions), and no job running");
        if keep.clicked() {
            out.push(Command::KeepOptimizing);
        }
    });
    if released && ctx.settings.job.auto_run && !ctx.state.busy() {
        out.push(Command::Transform);
    }
    if ctx.state.busy() {
        if let Some(p) = &ctx.state.progress {
            let per_pass = match p.pass {
                0 => ctx.settings.job.first_pass_iterations,
                _ => ctx.settings.job.iterations,
            }
            .max(1);
            let frac = (p.pass as f32 + (p.iteration as f32 / per_pass as f32).min(1.0)) / p.passes.max(1) as f32;
            ui.add(egui::ProgressBar::new(frac).show_percentage().text(format!(
                "{} {}/{}",
                p.name,
                p.pass + 1,
                p.passes
            )));
            ui.monospace(format!("iteration {}  J = {:.4e}", p.iteration, p.terms.j));
            ui.monospace(format!(
                "J_joints {:.3e}  J_balance {:.3e}\neffort {:.3e}  tracking {:.3e}\nplant {:.3e}  slide {:.3e}\nground {:.3e}  limits {:.3e}\ntempo {:.3e}  boundary {:.3e}\ntotal {:.4e}  |grad| {:.2e}",
                p.terms.j_joints,
                p.terms.j_balance,
                p.terms.effort,
                p.terms.tracking,
                p.terms.plant,
                p.terms.slide,
                p.terms.ground,
                p.terms.limits,
                p.terms.tempo,
                p.terms.boundary,
                p.terms.total,
                p.gradient_norm
            ));
        } else {
            ui.add(egui::ProgressBar::new(0.0).text("setting up..."));
        }
    } else if let Some(r) = &ctx.state.result {
        // The verdict first, in its colour: what the result can be trusted for.
        let (verdict, text) = r.transformed.report.verdict();
        let colour = match verdict {
            sinew::transform::Verdict::Feasible => egui::Color32::from_rgb(90, 190, 100),
            sinew::transform::Verdict::NotConverged => egui::Color32::from_rgb(230, 160, 40),
            sinew::transform::Verdict::NotFeasible | sinew::transform::Verdict::Failed => {
                egui::Color32::from_rgb(230, 80, 70)
            }
        };
        ui.colored_label(colour, format!("result: {text}"));
        for pass in &r.transformed.report.passes {
            ui.monospace(format!(
                "{}: J {:.3e} -> {:.3e} ({} it, {:?}, residual RMS {:.2})",
                pass.name, pass.before.j, pass.after.j, pass.iterations, pass.status, pass.residual.rms
            ));
        }
        if let Some(b) = &r.belt {
            ui.label(b.as_str());
        }
        for w in &r.contact_warnings {
            ui.colored_label(egui::Color32::from_rgb(230, 160, 40), format!("warning: {w}"));
        }
    }
}

/// Optimizer settings: frame rate, iterations, crop, auto re-run, balance term.
fn optimizer_ui(ui: &mut egui::Ui, ctx: &ViewCtx<'_>, out: &mut Vec<Command>) {
    ui.collapsing("Optimizer", |ui| {
        let mut j = ctx.settings.job.clone();
        ui.add(egui::Slider::new(&mut j.sample_rate, 15.0..=120.0).suffix(" Hz").text("frame rate"));
        ui.add(egui::Slider::new(&mut j.first_pass_iterations, 0..=300).text("first-pass iterations"));
        ui.add(egui::Slider::new(&mut j.iterations, 1..=300).text("iterations per pass"));
        let mut crop = j.crop.is_some();
        ui.checkbox(&mut crop, "transform only the start");
        let mut secs = j.crop.unwrap_or(1.0);
        ui.add_enabled(crop, egui::Slider::new(&mut secs, 0.3..=5.0).suffix(" s").text("crop"));
        j.crop = crop.then_some(secs);
        ui.checkbox(&mut j.auto_run, "re-run on slider release");
        ui.checkbox(&mut j.zmp_balance, "paper's ZMP balance term (no chosen ground reaction)");
        contact_ui(ui, &mut j.contact);
        ui.add(
            egui::Slider::new(&mut j.contact_edge, 0.0..=0.15)
                .suffix(" s")
                .text("stance edges (stance timing may move; 0 = the plan)"),
        );
        if j != ctx.settings.job {
            out.push(Command::SetJob(j));
        }
    });
}

/// Contact settings (as `sinew transform`'s flags): height and speed limits, the treadmill.
fn contact_ui(ui: &mut egui::Ui, c: &mut sinew::contact_plan::ContactSettings) {
    use sinew::contact_plan::Treadmill;
    let t = &mut c.thresholds;
    ui.add(egui::Slider::new(&mut t.max_height, 0.0..=0.2).suffix(" m").text("contact height"));
    ui.add(egui::Slider::new(&mut t.max_speed, 0.0..=3.0).suffix(" m/s").text("contact speed"));
    let mut kind = match c.treadmill {
        Treadmill::Off => 0,
        Treadmill::Auto => 1,
        Treadmill::Speed { .. } => 2,
    };
    ui.horizontal(|ui| {
        ui.label("treadmill");
        ui.radio_value(&mut kind, 0, "off");
        ui.radio_value(&mut kind, 1, "auto");
        ui.radio_value(&mut kind, 2, "speed");
    });
    let (mut speed, direction) = match c.treadmill {
        Treadmill::Speed { speed, direction } => (speed, direction),
        _ => (1.2, None),
    };
    ui.add_enabled(kind == 2, egui::Slider::new(&mut speed, 0.0..=10.0).suffix(" m/s").text("belt speed"));
    c.treadmill = match kind {
        1 => Treadmill::Auto,
        2 => Treadmill::Speed { speed, direction },
        _ => Treadmill::Off,
    };
}

/// Exports (`.glb`, `.bvh`, `.mot`, forces `.csv`) and session save/load.
/// Where exports go by default: beside the input file (`DIR/STEM_sinew`), or `sinew_NAME` in
/// the working folder for an embedded motion.
#[must_use]
pub fn export_base(motion: &str) -> String {
    let p = std::path::Path::new(motion);
    let stem = p.file_stem().map_or_else(|| "result".into(), |s| s.to_string_lossy().into_owned());
    match p.parent().filter(|d| !d.as_os_str().is_empty() && p.extension().is_some()) {
        Some(dir) => dir.join(format!("{stem}_sinew")).display().to_string(),
        None => format!("sinew_{stem}"),
    }
}

fn export_ui(ui: &mut egui::Ui, ctx: &ViewCtx<'_>, out: &mut Vec<Command>) {
    ui.collapsing("Export and session", |ui| {
        // The field starts from the open motion's place (a new motion, a new default).
        let base_default = export_base(&ctx.state.motion_name);
        let (base, _) =
            ui.push_id(&ctx.state.motion_name, |ui| path_field(ui, "Export to", &base_default, 180.0)).inner;
        ui.horizontal_wrapped(|ui| {
            for (kind, label) in [
                (ExportKind::Glb, "Export .glb"),
                (ExportKind::Bvh, "Export .bvh"),
                (ExportKind::Mot, "Export .mot"),
                (ExportKind::ForcesCsv, "Export forces .csv"),
            ] {
                if ui.button(label).clicked() {
                    let path = if kind == ExportKind::ForcesCsv {
                        format!("{base}_forces.csv")
                    } else {
                        format!("{base}.{}", kind.extension())
                    };
                    out.push(Command::Export(kind, path.into()));
                }
            }
        });
        let (session, _) = path_field(ui, "Session", "sinew_session.json", 180.0);
        ui.horizontal(|ui| {
            if ui.button("Save session").clicked() {
                out.push(Command::SaveSession(session.clone().into()));
            }
            if ui.button("Load session").clicked() {
                out.push(Command::LoadSession(session.into()));
            }
        });
    });
}

/// Play, pause, scrub, speed, loop; frame and time.
pub fn timeline_ui(ui: &mut egui::Ui, ctx: &ViewCtx<'_>) -> Vec<Command> {
    let mut out = Vec::new();
    let Some(track) = ctx.shown() else { return out };
    ui.horizontal(|ui| {
        if ui.button(if ctx.state.playing { "Pause" } else { "Play" }).clicked() {
            out.push(Command::TogglePlay);
        }
        if ui.button("|<").on_hover_text("to the start").clicked() {
            out.push(Command::Seek(0.0));
        }
        let mut t = ctx.state.time;
        let d = track.duration();
        let w = (ui.available_width() - 520.0).max(80.0);
        ui.spacing_mut().slider_width = w;
        if ui.add(egui::Slider::new(&mut t, 0.0..=d).suffix(" s").text("time")).changed() {
            out.push(Command::Seek(t));
        }
        ui.spacing_mut().slider_width = 80.0;
        let mut p: Playback = ctx.settings.playback.clone();
        ui.add(egui::Slider::new(&mut p.speed, 0.05..=4.0).logarithmic(true).text("speed"));
        ui.checkbox(&mut p.looping, "loop");
        if p != ctx.settings.playback {
            out.push(Command::SetPlayback(p));
        }
        let f = track.frame_at(ctx.state.time);
        ui.monospace(format!("frame {}/{}  t = {:.3} s", f + 1, track.time.len(), ctx.state.time));
    });
    out
}

/// The plots: J per iteration, a joint angle, activations, τ_ext and s, the repetition signature.
pub fn plots_ui(ui: &mut egui::Ui, ctx: &ViewCtx<'_>) -> Vec<Command> {
    let mut out = Vec::new();
    let h = 120.0;
    let result = ctx.state.result.as_ref();

    ui.strong("log10 J per iteration");
    let j: Vec<[f64; 2]> = if ctx.state.busy() || result.is_none() {
        ctx.state.j_live.clone()
    } else {
        result
            .map(|r| r.transformed.report.passes.iter().flat_map(|p| p.j_history.iter().copied()).collect::<Vec<_>>())
            .unwrap_or_default()
            .into_iter()
            .enumerate()
            .map(|(k, v)| {
                let k = k as f64;
                [k, v]
            })
            .collect()
    };
    let j_log: Vec<[f64; 2]> = j.iter().filter(|p| p[1] > 0.0).map(|p| [p[0], p[1].log10()]).collect();
    Plot::new("plot-j")
        .height(h)
        .x_axis_label("iteration")
        .y_axis_label("log10 J [N²·m²·s]")
        .show(ui, |p| p.line(Line::new("J", j_log)));

    // Joint angle, original against transformed.
    let mut view = ctx.settings.view.clone();
    ui.horizontal(|ui| {
        ui.strong("joint angle");
        if let Some(track) = ctx.state.input_track.as_ref() {
            egui::ComboBox::from_label("coordinate").selected_text(view.plot_coordinate.clone()).show_ui(ui, |ui| {
                for c in track.model.coordinates() {
                    ui.selectable_value(&mut view.plot_coordinate, c.name.clone(), &c.name);
                }
            });
        }
    });
    let series = |track: &crate::data::Track| -> Vec<[f64; 2]> {
        let Some(c) = track.model.coordinate_id(&view.plot_coordinate) else { return Vec::new() };
        let rot = track.model.coordinates()[c.index()].motion_type == sinew::model::spec::MotionType::Rotational;
        track
            .time
            .iter()
            .zip(&track.q)
            .map(|(t, q)| [*t, if rot { q[c.index()].to_degrees() } else { q[c.index()] }])
            .collect()
    };
    let original = ctx.state.input_track.as_deref().map(series).unwrap_or_default();
    let transformed = result.map(|r| series(&r.track)).unwrap_or_default();
    let rotational = ctx.state.input_track.as_ref().and_then(|t| {
        let c = t.model.coordinate_id(&view.plot_coordinate)?;
        Some(t.model.coordinates()[c.index()].motion_type == sinew::model::spec::MotionType::Rotational)
    });
    let unit = if rotational == Some(false) { "[m]" } else { "[deg]" };
    // The stretches where the result moves away from the original: more than 5° (or 2 cm).
    let threshold = if rotational == Some(false) { 0.02 } else { 5.0 };
    let changed = changed_stretches(&original, &transformed, threshold);
    let (lo, hi) = original
        .iter()
        .chain(&transformed)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])));
    Plot::new("plot-joint")
        .height(h)
        .legend(Legend::default())
        .x_axis_label("time [s]")
        .y_axis_label(format!("{} {unit}", view.plot_coordinate))
        .show(ui, |p| {
            let name = format!("changed > {threshold} {}", unit.trim_matches(['[', ']']));
            for (t0, t1) in &changed {
                let band = vec![[*t0, lo], [*t1, lo], [*t1, hi], [*t0, hi]];
                p.polygon(
                    egui_plot::Polygon::new(name.as_str(), band)
                        .fill_color(Color32::from_rgba_unmultiplied(240, 150, 60, 40))
                        .stroke(egui::Stroke::NONE),
                );
            }
            p.line(Line::new("original", original));
            if !transformed.is_empty() {
                p.line(Line::new("transformed", transformed));
            }
        });

    // The gait diagram, once there is a result: stance bars per foot, original against result.
    if let Some(r) = result {
        gait_diagram(ui, &r.gait);
    }

    ui.strong("muscle activations (rows: muscles, time ->; hover for names and values)");
    if let (Some(tex), Some(r)) = (&ctx.state.heatmap, result) {
        let w = ui.available_width();
        let resp = ui.add(egui::Image::new((tex.id(), egui::vec2(w, 92.0))).sense(Sense::hover()));
        if let Some(text) = resp.hover_pos().and_then(|pos| heatmap_value(&r.track, resp.rect, pos)) {
            resp.on_hover_text_at_pointer(text);
        }
    } else {
        ui.label("press Transform to compute activations");
    }
    legend_bar(ui);

    ui.strong("|tau_ext| and |s| over time");
    let (tau, s): (Vec<[f64; 2]>, Vec<[f64; 2]>) = result
        .map(|r| {
            let f = &r.transformed.frames;
            (
                f.time.iter().zip(&f.tau_ext_sq).map(|(t, v)| [*t, v.max(0.0).sqrt()]).collect(),
                f.time.iter().zip(&f.balance_sq).map(|(t, v)| [*t, v.max(0.0).sqrt()]).collect(),
            )
        })
        .unwrap_or_default();
    Plot::new("plot-residuals")
        .height(h)
        .legend(Legend::default())
        .x_axis_label("time [s]")
        .y_axis_label("N·m or N")
        .show(ui, |p| {
            p.line(Line::new("|tau_ext| [N·m]", tau));
            p.line(Line::new("|s| [N·m, N]", s));
        });

    // Shown only when it applies: a result with repetitions.
    let reps: Vec<[f64; 2]> = result
        .map(|r| {
            r.transformed
                .report
                .passes
                .iter()
                .filter(|p| p.name.starts_with("repetition"))
                .enumerate()
                .map(|(k, p)| {
                    let k = (k + 1) as f64;
                    [k, p.signature.ankle_peak[0].max(p.signature.ankle_peak[1])]
                })
                .collect()
        })
        .unwrap_or_default();
    if !reps.is_empty() {
        ui.strong("kick height per repetition [m]");
        Plot::new("plot-reps").height(h).x_axis_label("repetition").y_axis_label("highest ankle [m]").show(ui, |p| {
            p.line(Line::new("ankle peak", reps.clone()));
            p.points(Points::new("repetitions", reps).radius(3.0));
        });
    }

    if view != ctx.settings.view {
        out.push(Command::SetView(view));
    }
    out
}

/// The time stretches `[t0, t1]` where `changed` differs from `original` (linearly
/// interpolated at `changed`'s times) by more than `threshold`; both are `[t, y]` samples in
/// time order.
#[must_use]
pub fn changed_stretches(original: &[[f64; 2]], changed: &[[f64; 2]], threshold: f64) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    if original.len() < 2 {
        return out;
    }
    let mut open: Option<f64> = None;
    let mut last = f64::NAN;
    for &[t, y] in changed {
        let k = original.partition_point(|p| p[0] < t).clamp(1, original.len() - 1);
        let ([ta, ya], [tb, yb]) = (original[k - 1], original[k]);
        let inside = t >= original[0][0] && t <= original[original.len() - 1][0];
        let w = if tb > ta { ((t - ta) / (tb - ta)).clamp(0.0, 1.0) } else { 0.0 };
        let differs = inside && (y - (ya + w * (yb - ya))).abs() > threshold;
        match (differs, open) {
            (true, None) => open = Some(t),
            (false, Some(t0)) => {
                out.push((t0, last));
                open = None;
            }
            _ => {}
        }
        last = t;
    }
    if let Some(t0) = open {
        out.push((t0, last));
    }
    out
}

/// What the heat map shows under `pos` in `rect`: the muscle (row), the time (column) and
/// its activation.
#[must_use]
pub fn heatmap_value(track: &crate::data::Track, rect: egui::Rect, pos: egui::Pos2) -> Option<String> {
    let acts = track.activations.as_ref()?;
    let nm = track.model.nmuscles();
    let nf = track.time.len();
    if nm == 0 || nf == 0 || !rect.contains(pos) {
        return None;
    }
    let fx = ((pos.x - rect.left()) / rect.width()).clamp(0.0, 0.999_999);
    let fy = ((pos.y - rect.top()) / rect.height()).clamp(0.0, 0.999_999);
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss, clippy::cast_precision_loss)]
    let (f, m) = (((fx * nf as f32) as usize).min(nf - 1), ((fy * nm as f32) as usize).min(nm - 1));
    let a = acts.get(f)?.get(m)?;
    Some(format!("{} at {:.2} s: activation {a:.2}", track.model.muscles()[m].name, track.time[f]))
}

/// Stance bars per foot (from foot heights and speeds): rows, top to bottom, right foot
/// original and result, left foot original and result; time in seconds.
fn gait_diagram(ui: &mut egui::Ui, gait: &[[Vec<(f64, f64)>; 2]; 2]) {
    ui.strong("gait diagram: stance per foot [s] (rows: R original, R result, L original, L result)");
    let colours = [Color32::from_rgb(140, 170, 220), Color32::from_rgb(240, 150, 60)];
    let names = ["original", "result"];
    Plot::new("plot-gait").height(70.0).legend(Legend::default()).show_y(false).x_axis_label("time [s]").show(
        ui,
        |p| {
            for foot in 0..2 {
                for (k, name) in names.iter().enumerate() {
                    // Right foot on top: rows 3 and 2, left 1 and 0.
                    #[allow(clippy::cast_precision_loss)]
                    let y = (3 - 2 * foot - k) as f64;
                    for (t0, t1) in &gait[k][foot] {
                        p.line(Line::new(*name, vec![[*t0, y], [*t1, y]]).color(colours[k]).width(6.0));
                    }
                }
            }
        },
    );
}

/// The activation colour scale (0 ... 1).
fn legend_bar(ui: &mut egui::Ui) {
    ui.horizontal(|ui| {
        ui.label("activation 0");
        let (rect, _) = ui.allocate_exact_size(egui::vec2(120.0, 12.0), Sense::hover());
        let n = 24;
        for k in 0..n {
            let (a0, a1) = (k as f32 / n as f32, (k + 1) as f32 / n as f32);
            let r = egui::Rect::from_min_max(
                egui::pos2(rect.left() + rect.width() * a0, rect.top()),
                egui::pos2(rect.left() + rect.width() * a1, rect.bottom()),
            );
            let c = activation_color(f64::from(a0));
            let px = |x: f32| (x * 255.0).round() as u8;
            ui.painter().rect_filled(r, 0.0, Color32::from_rgb(px(c[0]), px(c[1]), px(c[2])));
        }
        ui.label("1");
    });
}

/// The camera presets of the 3D view: name, yaw and pitch \[rad\] (see
/// [`crate::camera::OrbitCamera`]): the subject's side, its front (it walks toward the camera),
/// and from above.
pub const CAMERA_PRESETS: [(&str, f32, f32); 3] =
    [("side", 0.0, 0.1), ("front", std::f32::consts::FRAC_PI_2, 0.1), ("top", 0.0, 1.45)];

/// The 3D view: orbit (left drag), pan (right or middle drag), zoom (scroll), reset (double click
/// or R); overlay toggles and the legend.
pub fn viewport_ui(ui: &mut egui::Ui, ctx: &ViewCtx<'_>) -> Vec<Command> {
    let mut out = Vec::new();
    let mut view = ctx.settings.view.clone();
    ui.horizontal(|ui| {
        ui.checkbox(&mut view.muscles, "muscles");
        ui.checkbox(&mut view.balance, "balance");
        ui.checkbox(&mut view.forces, "forces");

        ui.checkbox(&mut view.follow, "follow");
        egui::ComboBox::from_label("original")
            .selected_text(match view.ghost {
                GhostMode::Off => "hidden",
                GhostMode::Over => "over",
                GhostMode::Beside => "beside",
            })
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut view.ghost, GhostMode::Off, "hidden");
                ui.selectable_value(&mut view.ghost, GhostMode::Over, "over");
                ui.selectable_value(&mut view.ghost, GhostMode::Beside, "beside");
            });
        if ui.button("Reset view").clicked() {
            out.push(Command::ResetView);
        }
    });
    // Camera presets: the subject walks along +x, so the side view looks along −z.
    ui.horizontal(|ui| {
        ui.label("camera");
        for (name, yaw, pitch) in CAMERA_PRESETS {
            if ui.button(name).clicked() {
                view.camera.yaw = yaw;
                view.camera.pitch = pitch;
            }
        }
        ui.separator();
        ui.checkbox(&mut view.footprints, "footprints");
        ui.checkbox(&mut view.difference, "difference")
            .on_hover_text("The result's bones turn pink where their joints differ from the original (full at 15°)");
    });
    let (rect, response) = ui.allocate_exact_size(ui.available_size(), Sense::click_and_drag());
    let d = response.drag_delta();
    if response.dragged_by(egui::PointerButton::Primary) {
        view.camera.orbit(d.x, d.y);
    } else if response.dragged_by(egui::PointerButton::Secondary) || response.dragged_by(egui::PointerButton::Middle) {
        view.camera.pan_by(d.x, d.y);
    }
    if response.hovered() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            view.camera.zoom(scroll);
        }
    }
    if response.double_clicked() {
        out.push(Command::ResetView);
    }
    // A click or drag in the 3D view takes the keyboard from any widget, so that Space, the
    // arrows and Ctrl+Z reach the viewer's shortcuts.
    if response.clicked() || response.drag_started() {
        ui.memory_mut(|m| {
            if let Some(id) = m.focused() {
                m.surrender_focus(id);
            }
        });
    }
    if let Some(scene) = &ctx.scene {
        let ppp = ui.ctx().pixels_per_point();
        let size = [(rect.width() * ppp).round() as u32, (rect.height() * ppp).round() as u32];
        let u = uniforms(&view.camera, ctx.target, rect.width() / rect.height().max(1.0), ctx.state.gravity_tilt());
        ui.painter().add(egui_wgpu::Callback::new_paint_callback(
            rect,
            ViewportCallback { scene: scene.clone(), uniforms: u, size },
        ));
    } else {
        ui.painter().rect_filled(rect, 0.0, Color32::from_gray(35));
        ui.painter().text(
            rect.center(),
            egui::Align2::CENTER_CENTER,
            "3D view needs wgpu",
            egui::FontId::proportional(14.0),
            Color32::GRAY,
        );
    }
    legend(ui, rect);
    if view != ctx.settings.view {
        out.push(Command::SetView(view));
    }
    out
}

/// The viewport's legend: the overlay colours and the activation scale, top left of `rect`.
fn legend(ui: &egui::Ui, rect: egui::Rect) {
    let painter = ui.painter_at(rect);
    let mut y = rect.top() + 8.0;
    for (label, c) in [
        ("ZMP", crate::scene::ZMP),
        ("centre of mass", crate::scene::COM),
        ("support polygon", crate::scene::SUPPORT),
        ("ground reaction", crate::scene::GRF),
        ("elastic band", crate::scene::BAND),
        ("original (ghost)", [0.55, 0.75, 1.0, 1.0]),
    ] {
        let px = |x: f32| (x * 255.0).round() as u8;
        let col = Color32::from_rgb(px(c[0]), px(c[1]), px(c[2]));
        painter.circle_filled(egui::pos2(rect.left() + 14.0, y + 6.0), 4.0, col);
        painter.text(
            egui::pos2(rect.left() + 24.0, y),
            egui::Align2::LEFT_TOP,
            label,
            egui::FontId::proportional(12.0),
            Color32::LIGHT_GRAY,
        );
        y += 16.0;
    }
    let bar = egui::Rect::from_min_size(egui::pos2(rect.left() + 10.0, y + 6.0), egui::vec2(100.0, 8.0));
    for k in 0..20 {
        let a = k as f32 / 20.0;
        let r = egui::Rect::from_min_size(
            egui::pos2(bar.left() + bar.width() * a, bar.top()),
            egui::vec2(bar.width() / 20.0 + 0.5, bar.height()),
        );
        let c = activation_color(f64::from(a));
        let px = |x: f32| (x * 255.0).round() as u8;
        painter.rect_filled(r, 0.0, Color32::from_rgb(px(c[0]), px(c[1]), px(c[2])));
    }
    painter.text(
        egui::pos2(bar.left(), bar.bottom() + 2.0),
        egui::Align2::LEFT_TOP,
        "muscle activation 0 -> 1",
        egui::FontId::proportional(12.0),
        Color32::LIGHT_GRAY,
    );
}
