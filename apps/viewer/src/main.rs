//! `sinew-viewer`: the window, or `--screenshot OUT.png` for one offscreen frame.

use anyhow::{Context, Result, bail};
use sinew_viewer::screenshot::{ScreenshotOptions, write_screenshot};

const USAGE: &str = "usage: sinew-viewer [--session SESSION.json | --screenshot OUT.png [--motion M] [--model MODEL] [--time T] [--size WxH] [--yaw DEG] [--transform [CONDITIONS.json]]]";

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "--help" || a == "-h") {
        println!("{USAGE}");
        return Ok(());
    }
    if args.is_empty() {
        return run_window(None);
    }
    if args[0] == "--session" {
        // The window, opening a saved session (its motion, model, conditions and result).
        let [_, path] = args.as_slice() else { bail!("--session takes one file and nothing else\n{USAGE}") };
        return run_window(Some(path.into()));
    }
    let mut out = None;
    let mut o = ScreenshotOptions::default();
    let mut it = args.into_iter().peekable();
    while let Some(a) = it.next() {
        let mut value = |name: &str| it.next().with_context(|| format!("{name} needs a value\n{USAGE}"));
        match a.as_str() {
            "--screenshot" => out = Some(value("--screenshot")?),
            "--motion" => o.motion = value("--motion")?,
            "--model" => o.model = value("--model")?,
            "--time" => o.time = value("--time")?.parse().context("--time: a number of seconds")?,
            "--size" => {
                let v = value("--size")?;
                let (w, h) = v.split_once('x').context("--size: WxH")?;
                o.size = [w.parse().context("--size width")?, h.parse().context("--size height")?];
            }
            "--yaw" => o.yaw_deg = Some(value("--yaw")?.parse().context("--yaw: a number of degrees")?),
            "--transform" => {
                let file = if it.peek().is_some_and(|n| !n.starts_with("--")) {
                    it.next().unwrap_or_default()
                } else {
                    String::new()
                };
                o.transform = Some(file);
            }
            other => bail!("unknown argument `{other}`\n{USAGE}"),
        }
    }
    let out = out.with_context(|| format!("options without --screenshot\n{USAGE}"))?;
    write_screenshot(&o, std::path::Path::new(&out))?;
    eprintln!("wrote {out}");
    Ok(())
}

fn run_window(session: Option<std::path::PathBuf>) -> Result<()> {
    let options = eframe::NativeOptions {
        renderer: eframe::Renderer::Wgpu,
        viewport: egui::ViewportBuilder::default().with_inner_size([1400.0, 860.0]).with_title("Sinew"),
        ..Default::default()
    };
    eframe::run_native(
        "Sinew",
        options,
        Box::new(move |cc| {
            let mut app = sinew_viewer::App::new(cc);
            if let Some(path) = session {
                app.apply(sinew_viewer::command::Command::LoadSession(path));
            }
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| anyhow::anyhow!("the window could not start: {e}"))
}
