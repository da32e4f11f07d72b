//! The offscreen renderer (`--screenshot`): a small snapshot, GL pinned.

use sinew_viewer::screenshot::{ScreenshotOptions, screenshot};

#[test]
fn offscreen_frame_of_the_walk() {
    let options = ScreenshotOptions {
        size: [320, 200],
        time: 0.8,
        backends: Some(egui_wgpu::wgpu::Backends::GL),
        ..ScreenshotOptions::default()
    };
    let image = screenshot(&options).expect("renders headless on GL");
    assert_eq!(image.dimensions(), (320, 200));
    // Not just the background: bones and muscles were drawn.
    let bg = image.get_pixel(0, 0).0;
    let drawn = image.pixels().filter(|p| p.0 != bg).count();
    assert!(drawn > 2000, "{drawn} pixels differ from the background");
    egui_kittest::image_snapshot(&image, "offscreen_walk");
}
