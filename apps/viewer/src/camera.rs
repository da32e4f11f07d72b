//! Orbit camera: yaw and pitch about a target point, a distance, and a pan offset.

use glam::{Mat4, Vec3};
use serde::{Deserialize, Serialize};

/// An orbit camera (persisted with the settings).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OrbitCamera {
    /// Rotation about the vertical axis \[rad\]; 0 looks along −z (the subject's side).
    pub yaw: f32,
    /// Elevation above the horizon \[rad\], within ±1.5.
    pub pitch: f32,
    /// Distance from the target \[m\], 0.3 to 30.
    pub distance: f32,
    /// Pan offset added to the followed target \[m\].
    pub pan: [f32; 3],
    /// Vertical field of view \[rad\].
    pub fov_y: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self { yaw: 0.55, pitch: 0.25, distance: 3.6, pan: [0.0, 0.0, 0.0], fov_y: 0.8 }
    }
}

impl OrbitCamera {
    /// Eye position for the target `target` \[m\].
    #[must_use]
    pub fn eye(&self, target: Vec3) -> Vec3 {
        let t = target + Vec3::from(self.pan);
        let dir = Vec3::new(self.yaw.sin() * self.pitch.cos(), self.pitch.sin(), self.yaw.cos() * self.pitch.cos());
        t + dir * self.distance
    }

    /// View-projection matrix (wgpu clip space, depth 0..1) for an `aspect` (width / height).
    #[must_use]
    pub fn view_proj(&self, target: Vec3, aspect: f32) -> Mat4 {
        let t = target + Vec3::from(self.pan);
        let view = glam::camera::rh::view::look_at_mat4(self.eye(target), t, Vec3::Y);
        let proj = glam::camera::rh::proj::directx::perspective(self.fov_y, aspect.max(1e-3), 0.05, 100.0);
        proj * view
    }

    /// [`OrbitCamera::view_proj`] of a world turned by `tilt` \[rad\] about ground's z axis, so
    /// that a tilted gravity points down on screen and level ground shows as the slope it
    /// stands for (uphill for a positive tilt, the subject walking along +x).
    #[must_use]
    pub fn view_proj_tilted(&self, target: Vec3, aspect: f32, tilt: f32) -> Mat4 {
        let turn = Mat4::from_rotation_z(tilt);
        self.view_proj(turn.transform_point3(target), aspect) * turn
    }

    /// Orbits by a mouse drag of `(dx, dy)` points.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx * 0.008;
        self.pitch = (self.pitch + dy * 0.008).clamp(-1.5, 1.5);
    }

    /// Pans by a drag of `(dx, dy)` points (screen-aligned, scaled by the distance).
    pub fn pan_by(&mut self, dx: f32, dy: f32) {
        let right = Vec3::new(self.yaw.cos(), 0.0, -self.yaw.sin());
        let up = Vec3::Y;
        let k = self.distance * 0.0015;
        let p = Vec3::from(self.pan) - right * dx * k + up * dy * k;
        self.pan = p.into();
    }

    /// Zooms by a scroll of `dy` points (positive: closer).
    pub fn zoom(&mut self, dy: f32) {
        self.distance = (self.distance * (-dy * 0.002).exp()).clamp(0.3, 30.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Turned by the tilt, a gravity tilted backwards points straight down on screen, and the
    /// ground ahead (+x) rises: the uphill slope.
    #[test]
    fn a_tilted_world_turns_gravity_down() {
        let tilt = 30_f32.to_radians();
        let turn = Mat4::from_rotation_z(tilt);
        let g = Vec3::new(-tilt.sin(), -tilt.cos(), 0.0);
        assert!((turn.transform_vector3(g) - Vec3::new(0.0, -1.0, 0.0)).length() < 1e-6);
        assert!(turn.transform_vector3(Vec3::X).y > 0.4);
        // The camera's matrix is the untilted one of the turned world.
        let cam = OrbitCamera::default();
        let p = Vec3::new(0.3, 0.2, -0.1);
        let a = cam.view_proj_tilted(Vec3::ZERO, 1.5, tilt) * p.extend(1.0);
        let b = cam.view_proj(Vec3::ZERO, 1.5) * turn.transform_point3(p).extend(1.0);
        assert!((a - b).length() < 1e-5);
    }
}
