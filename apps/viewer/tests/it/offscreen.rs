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

/// The full-body model draws its arms: from the front, the embedded full-body walk covers more
/// of the frame than the same walk on gait2392 (its torso capsule is shorter, but two arms and
/// a shoulder bar are added).
#[test]
fn offscreen_frame_of_the_full_body_shows_the_arms() {
    let drawn = |motion: &str, model: &str| {
        let options = ScreenshotOptions {
            size: [320, 200],
            time: 0.8,
            motion: motion.into(),
            model: model.into(),
            yaw_deg: Some(90.0),
            backends: Some(egui_wgpu::wgpu::Backends::GL),
            ..ScreenshotOptions::default()
        };
        let image = screenshot(&options).expect("renders headless on GL");
        let bg = image.get_pixel(0, 0).0;
        // Bone pixels: light grey (the capsules), not the grid, muscles or background.
        image.pixels().filter(|p| p.0 != bg && p.0[0] > 120 && p.0[1] > 120 && p.0[2] > 110).count()
    };
    let (arms, legs) = (drawn("walk_fullbody", "fullbody"), drawn("walk", "gait2392"));
    println!("bone pixels: full body {arms}, gait2392 {legs}");
    assert!(arms as f64 > 1.15 * legs as f64, "full body {arms} vs gait2392 {legs} bone pixels");
}
