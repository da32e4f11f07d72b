//! Foot contact points: the points of the feet that can touch the ground (heel, first and
//! fifth metatarsal heads, toe tip), used by the balance term and the ground-reaction choice.

use crate::spec::{ContactPointSpec, ModelSpec};

/// Sinew's foot contact points for the gait2392 family, in the right foot's body frames
/// `(name, body, location [m])`; the left foot mirrors `z`.
///
/// Chosen by Sinew from gait2392's foot geometry (not from a publication): the calcaneus frame
/// has its origin at the back of the heel, x forward, the MTP joint 0.1788 m ahead; points sit
/// 1 cm below the frame origins, which puts them within about 1 cm of the floor in the
/// model's default standing pose.
pub const GAIT2392_RIGHT_FOOT: [(&str, &str, [f64; 3]); 4] = [
    ("heel", "calcn", [0.01, -0.01, 0.0]),
    ("met1", "calcn", [0.17, -0.01, -0.025]),
    ("met5", "calcn", [0.155, -0.01, 0.045]),
    ("toe", "toes", [0.06, -0.01, -0.01]),
];

/// The generic gait2392 calcaneus-to-toes (MTP joint) offset length \[m\], to size the feet of
/// scaled models.
const GAIT2392_MTP_OFFSET: f64 = 0.178_814_446_843_648_5;

impl ModelSpec {
    /// Adds Sinew's foot contact points when the model has gait2392's feet (`calcn_r`,
    /// `toes_r`, `calcn_l`, `toes_l`) and no contact points yet. Returns whether it did.
    ///
    /// For scaled models the points are scaled by the ratio of the model's calcaneus-to-toes
    /// offset to gait2392's (one factor per foot): an approximation of the Scale tool's
    /// per-axis factors, which an `.osim` file does not record.
    pub fn add_gait2392_foot_contacts(&mut self) -> bool {
        if !self.contact_points.is_empty() {
            return false;
        }
        let mut points = Vec::new();
        for side in ["r", "l"] {
            let calcn = format!("calcn_{side}");
            let toes = format!("toes_{side}");
            if !self.bodies.iter().any(|b| b.name == calcn) || !self.bodies.iter().any(|b| b.name == toes) {
                return false;
            }
            let factor = self.joints.iter().find(|j| j.child.body == toes && j.parent.body == calcn).map_or(1.0, |j| {
                let t = j.parent.translation;
                (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt() / GAIT2392_MTP_OFFSET
            });
            let mirror = if side == "r" { 1.0 } else { -1.0 };
            for (name, body, loc) in GAIT2392_RIGHT_FOOT {
                points.push(ContactPointSpec {
                    name: format!("{name}_{side}"),
                    body: format!("{body}_{side}"),
                    location: [loc[0] * factor, loc[1] * factor, loc[2] * factor * mirror],
                });
            }
        }
        self.contact_points = points;
        true
    }
}
