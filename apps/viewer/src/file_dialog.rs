//! A file dialog drawn with egui (no native toolkit to build): one folder's sub-folders and the
//! files the viewer opens, a path field, the recent files. Its state lives in the runtime
//! ([`FileDialog`]); the panel ([`dialog_ui`]) returns commands like every other panel.

use std::path::{Path, PathBuf};

use crate::command::{Command, ViewCtx};

/// Extensions the viewer opens (motions, clips, models, sessions).
pub const OPENABLE: &[&str] = &["json", "bvh", "mot", "sto", "osim"];

/// Most entries listed in one folder (the rest are counted, not shown).
pub const MAX_ENTRIES: usize = 2000;

/// One listed entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// File or folder name.
    pub name: String,
    /// Full path.
    pub path: PathBuf,
    /// A folder.
    pub is_dir: bool,
    /// Size \[bytes\] (0 for folders).
    pub size: u64,
}

/// The dialog's state: the folder shown and its entries.
#[derive(Debug, Clone, PartialEq)]
pub struct FileDialog {
    /// The folder shown.
    pub dir: PathBuf,
    /// Its sub-folders (first) and openable files, by name.
    pub entries: Vec<Entry>,
    /// Entries left out (past [`MAX_ENTRIES`]).
    pub hidden: usize,
    /// The entry chosen (single click).
    pub selected: Option<PathBuf>,
    /// Why the folder could not be listed.
    pub error: Option<String>,
}

impl FileDialog {
    /// The dialog on `dir` (listed now).
    #[must_use]
    pub fn at(dir: &Path) -> Self {
        let mut d = Self { dir: dir.to_owned(), entries: Vec::new(), hidden: 0, selected: None, error: None };
        d.list();
        d
    }

    /// Lists the folder again: sub-folders (not hidden ones) and the files with an
    /// [`OPENABLE`] extension.
    pub fn list(&mut self) {
        self.entries.clear();
        self.hidden = 0;
        self.error = None;
        let read = match std::fs::read_dir(&self.dir) {
            Ok(r) => r,
            Err(e) => {
                self.error = Some(format!("cannot list {}: {e}", self.dir.display()));
                return;
            }
        };
        for entry in read.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') {
                continue;
            }
            let path = entry.path();
            let meta = entry.metadata().ok();
            let is_dir = meta.as_ref().is_some_and(std::fs::Metadata::is_dir);
            let openable = path
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| OPENABLE.iter().any(|o| o.eq_ignore_ascii_case(e)));
            if !(is_dir || openable) {
                continue;
            }
            if self.entries.len() >= MAX_ENTRIES {
                self.hidden += 1;
                continue;
            }
            let size = if is_dir { 0 } else { meta.map_or(0, |m| m.len()) };
            self.entries.push(Entry { name, path, is_dir, size });
        }
        self.entries
            .sort_by(|a, b| b.is_dir.cmp(&a.is_dir).then_with(|| a.name.to_lowercase().cmp(&b.name.to_lowercase())));
    }
}

/// Where the dialog starts: the open file's folder, else the working folder.
#[must_use]
pub fn start_dir(motion_name: &str) -> PathBuf {
    let p = Path::new(motion_name);
    match p.parent().filter(|d| p.exists() && !d.as_os_str().is_empty()) {
        Some(d) => d.to_owned(),
        None => std::env::current_dir().unwrap_or_else(|_| ".".into()),
    }
}

/// A size in the units a person reads.
fn human(bytes: u64) -> String {
    #[allow(clippy::cast_precision_loss)]
    let b = bytes as f64;
    if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else if b >= 1e3 {
        format!("{:.0} KB", b / 1e3)
    } else {
        format!("{bytes} B")
    }
}

/// The dialog's window (when open): folder, entries, recent files, Open and Cancel.
pub fn dialog_ui(egui_ctx: &egui::Context, ctx: &ViewCtx<'_>) -> Vec<Command> {
    let mut out = Vec::new();
    let Some(d) = &ctx.state.file_dialog else { return out };
    let mut open = true;
    egui::Window::new("Open a motion, clip or model")
        .id(egui::Id::unique("sinew-file-dialog"))
        .collapsible(false)
        .default_size([520.0, 420.0])
        .open(&mut open)
        .show(egui_ctx, |ui| {
            ui.horizontal(|ui| {
                let up = ui.add_enabled(d.dir.parent().is_some(), egui::Button::new("Up"));
                if let Some(p) = d.dir.parent().filter(|_| up.clicked()) {
                    out.push(Command::Browse(Some(p.to_owned())));
                }
                ui.label(d.dir.display().to_string());
            });
            if let Some(e) = &d.error {
                ui.colored_label(egui::Color32::from_rgb(255, 110, 100), e);
            }
            egui::ScrollArea::vertical().max_height(260.0).auto_shrink([false, true]).show(ui, |ui| {
                for e in &d.entries {
                    let label =
                        if e.is_dir { format!("[{}]", e.name) } else { format!("{}   ({})", e.name, human(e.size)) };
                    let selected = d.selected.as_deref() == Some(e.path.as_path());
                    let r = ui.selectable_label(selected, label);
                    if e.is_dir && (r.clicked() || r.double_clicked()) {
                        out.push(Command::Browse(Some(e.path.clone())));
                    } else if r.double_clicked() {
                        out.push(Command::Open(e.path.display().to_string()));
                    } else if r.clicked() {
                        out.push(Command::BrowseSelect(e.path.clone()));
                    }
                }
                if d.hidden > 0 {
                    ui.label(format!("… and {} more", d.hidden));
                }
                if d.entries.is_empty() && d.error.is_none() {
                    ui.label("no folders or files the viewer opens here (.json, .bvh, .mot, .sto, .osim)");
                }
            });
            if !ctx.settings.recent.is_empty() {
                ui.separator();
                ui.label("Recent");
                for r in ctx.settings.recent.iter().rev() {
                    if ui.link(r).clicked() {
                        out.push(Command::Open(r.clone()));
                    }
                }
            }
            ui.separator();
            ui.horizontal(|ui| {
                let chosen = d.selected.clone();
                let open = ui.add_enabled(chosen.is_some(), egui::Button::new("Open selected"));
                if let Some(p) = chosen.filter(|_| open.clicked()) {
                    out.push(Command::Open(p.display().to_string()));
                }
                if ui.button("Close").clicked() {
                    out.push(Command::Browse(None));
                }
            });
        });
    if !open {
        out.push(Command::Browse(None));
    }
    out
}
