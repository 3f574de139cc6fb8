//! The `[sensor]` block of a spec: the depth and colour camera's model, from a named preset with
//! any field overridden (`preset = "xtion"` then `border_px = [0, 0, 0, 0]`).
//!
//! | preset | what | where its figures come from |
//! | --- | --- | --- |
//! | `xtion` (default) | Asus Xtion / Kinect v1, depth registered to colour | physical layout: projector 7.5 cm from the IR camera (Khoshelham and Elberink 2012, Smisek et al. 2011), the colour camera 2.5 cm from the IR camera between them; noise: Nguyen et al. 2012; shadow widths and registration border: fitted on the real PCL frame (`gazepick realism --fit`, docs/BENCHMARKS.md) |
//! | `clean` | the sensor of every figure before issue 28 (`scenes/occlusion200-clean.toml`) | no shadows, no border, no material dropouts |
//! | `d435` | Intel RealSense D435 class: active stereo, depth in the left IR camera's frame | 50 mm stereo baseline (Intel D400 datasheet); the left imager is the depth origin, so the "shadow" is the right imager's occlusion on the left of objects; RMS error < 2 % at 2 m (datasheet) as axial noise; 0.3-3 m; no registration border |

use serde::{Deserialize, Serialize};

/// The sensor models applied after rendering (see the module's table of presets).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// The preset the other fields start from: `xtion`, `clean` or `d435`.
    pub preset: String,
    /// Scale of the depth noise and of the edge and grazing dropouts (1 = the model; 0 = perfect
    /// depth, only mm rounding, range and the shadows).
    pub depth_noise: f64,
    /// Axial noise `sigma_z = a + c (z - 0.4 m)^2`: `[a, c]`, m and m per m^2 (Nguyen et al. 2012:
    /// `[0.0012, 0.0019]`).
    pub axial_noise_m: [f64; 2],
    /// Lateral noise, px (standard deviation of the pixel a depth is taken from).
    pub lateral_noise_px: f64,
    /// Disparity step, px (1/8 for the Kinect v1 / Xtion); 0: no quantisation.
    pub disparity_step_px: f64,
    /// Focal length times baseline of the disparity, px m (quantisation: 580 px x 0.075 m).
    pub disparity_fb_px_m: f64,
    /// Valid range, m.
    pub range_m: [f64; 2],
    /// Shadow of the light source (projector, or the second stereo imager): its offset along the
    /// image's `+x` from the camera the depth is registered to, m; the pixels it cannot see
    /// return nothing. 0: none.
    pub shadow_baseline_m: f64,
    /// Occlusion of the depth camera itself when depth is registered to another camera: its
    /// offset along `-x` from that camera, m (registered Xtion: the IR camera 2.5 cm from the
    /// colour camera). 0: none.
    pub occlusion_baseline_m: f64,
    /// How far the nearer surface beside a band reaches into it, px: `[shadow, occlusion]`
    /// (block matching's window reaches over an object's edge, so the bands are narrower than
    /// the geometry says and objects a little wider).
    pub edge_fattening_px: [u32; 2],
    /// Pixels without depth at the image's borders, `[left, top, right, bottom]` (a registered
    /// depth image does not cover the whole colour image).
    pub border_px: [u32; 4],
    /// Probability of no depth on a black surface, falling linearly to 0 at luminance 0.2.
    pub dark_dropout: f64,
    /// Probability of no depth on a surface of gloss 1 under a specular highlight (the pattern
    /// saturates) or at an oblique angle (it is reflected away), scaled by the surface's gloss.
    pub glossy_dropout: f64,
    /// Share of the pixels at a depth discontinuity that return a depth between the two surfaces
    /// (mixed / flying pixels; time-of-flight cameras have many, structured light few).
    pub flying_pixels: f64,
    /// Shift of the colour image against the depth image, px `[x, y]` (the residual of a
    /// factory registration; 0: none).
    pub colour_shift_px: [i32; 2],
    /// RGB noise standard deviation, 8-bit levels.
    pub rgb_noise: f64,
    /// Exposure gain range.
    pub exposure: [f64; 2],
}

/// The preset of a spec without one: the realistic Xtion (issue 28). `clean` reproduces the
/// figures published before it.
pub const DEFAULT_PRESET: &str = "xtion";

impl Default for SensorSpec {
    fn default() -> Self {
        Self::xtion()
    }
}

impl SensorSpec {
    /// The names of the presets.
    pub const PRESETS: [&'static str; 3] = ["xtion", "clean", "d435"];

    /// The sensor of the figures before issue 28: Nguyen noise, edge and grazing dropouts, no
    /// shadows, no border, no material dropouts.
    pub fn clean() -> Self {
        Self {
            preset: "clean".into(),
            depth_noise: 1.0,
            axial_noise_m: [0.0012, 0.0019],
            lateral_noise_px: 0.8,
            disparity_step_px: 1.0 / 8.0,
            disparity_fb_px_m: 580.0 * 0.075,
            range_m: [0.45, 4.5],
            shadow_baseline_m: 0.0,
            occlusion_baseline_m: 0.0,
            edge_fattening_px: [0, 0],
            border_px: [0; 4],
            dark_dropout: 0.0,
            glossy_dropout: 0.0,
            flying_pixels: 0.0,
            colour_shift_px: [0, 0],
            rgb_noise: 2.0,
            exposure: [0.85, 1.15],
        }
    }

    /// A registered Asus Xtion / Kinect v1 (the module's table says where each figure comes from).
    pub fn xtion() -> Self {
        Self {
            preset: "xtion".into(),
            // Fitted on the real PCL frame: 4.7 / 2.1 cm against 5 / 2.5 cm of the layout; the
            // fattening (fit: [2, 1]) set so that generated occlusion200 scenes (tuning seeds 1
            // and 2000, 20 scenes each) show the real frame's object-edge gaps on average (5.1 /
            // 3.15 px against 5.0 / 3.0).
            shadow_baseline_m: 0.047,
            occlusion_baseline_m: 0.021,
            edge_fattening_px: [5, 3],
            border_px: [23, 20, 33, 17],
            dark_dropout: 0.5,
            glossy_dropout: 0.5,
            flying_pixels: 0.0,
            colour_shift_px: [1, 0],
            ..Self::clean()
        }
    }

    /// An Intel RealSense D435-class active stereo camera, depth in its left imager's frame.
    pub fn d435() -> Self {
        Self {
            preset: "d435".into(),
            // RMS < 2 % at 2 m: about 0.5 % at 1 m, quadratic in range.
            axial_noise_m: [0.0008, 0.0024],
            lateral_noise_px: 0.5,
            disparity_step_px: 1.0 / 16.0,
            disparity_fb_px_m: 640.0 * 0.05,
            range_m: [0.3, 3.0],
            // The right imager sees the pattern from 5 cm to the left's +x.
            shadow_baseline_m: 0.05,
            occlusion_baseline_m: 0.0,
            border_px: [0; 4],
            dark_dropout: 0.3,
            glossy_dropout: 0.3,
            flying_pixels: 0.05,
            colour_shift_px: [0, 0],
            ..Self::clean()
        }
    }

    /// A preset by name.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "xtion" => Some(Self::xtion()),
            "clean" => Some(Self::clean()),
            "d435" => Some(Self::d435()),
            _ => None,
        }
    }

    /// Fill a `[sensor]` table's missing fields from its `preset` ([`DEFAULT_PRESET`]), so that
    /// serde then sees a whole block. Errors name the unknown preset.
    pub fn complete(table: &mut toml::Table) -> std::result::Result<(), String> {
        let name = match table.get("preset") {
            None => DEFAULT_PRESET.to_string(),
            Some(toml::Value::String(s)) => s.clone(),
            Some(other) => return Err(format!("preset must be a string, got {other}")),
        };
        let base = Self::preset(&name)
            .ok_or_else(|| format!("unknown preset {name:?}: one of {}", Self::PRESETS.join(", ")))?;
        let base = toml::Table::try_from(&base).map_err(|e| e.to_string())?;
        for (key, value) in base {
            table.entry(key).or_insert(value);
        }
        Ok(())
    }

    /// Range checks; `bad(key, message)` makes the error.
    pub fn check<E>(&self, bad: &dyn Fn(&str, String) -> E) -> std::result::Result<(), E> {
        let within = |key: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(bad(key, format!("{v} must be in [{lo}, {hi}]")))
            }
        };
        within("depth_noise", self.depth_noise, 0.0, 10.0)?;
        within("rgb_noise", self.rgb_noise, 0.0, 64.0)?;
        for (i, v) in self.axial_noise_m.iter().enumerate() {
            within(&format!("axial_noise_m[{i}]"), *v, 0.0, 0.1)?;
        }
        within("lateral_noise_px", self.lateral_noise_px, 0.0, 3.0)?;
        within("disparity_step_px", self.disparity_step_px, 0.0, 1.0)?;
        within("disparity_fb_px_m", self.disparity_fb_px_m, 1.0, 1000.0)?;
        within("shadow_baseline_m", self.shadow_baseline_m, 0.0, 0.5)?;
        within("occlusion_baseline_m", self.occlusion_baseline_m, 0.0, 0.5)?;
        within("dark_dropout", self.dark_dropout, 0.0, 1.0)?;
        within("glossy_dropout", self.glossy_dropout, 0.0, 1.0)?;
        within("flying_pixels", self.flying_pixels, 0.0, 1.0)?;
        let [near, far] = self.range_m;
        if !(near.is_finite() && far.is_finite() && 0.0 < near && near < far && far <= 20.0) {
            return Err(bad("range_m", format!("{:?} must be 0 < near < far <= 20 m", self.range_m)));
        }
        let [lo, hi] = self.exposure;
        if !(lo.is_finite() && hi.is_finite() && 0.1 <= lo && lo <= hi && hi <= 4.0) {
            return Err(bad("exposure", format!("{:?} must be a range lo <= hi inside [0.1, 4]", self.exposure)));
        }
        if self.edge_fattening_px.iter().any(|&k| k > 50) {
            return Err(bad("edge_fattening_px", format!("{:?} must be <= 50 px", self.edge_fattening_px)));
        }
        if self.border_px.iter().any(|&b| b > 1000) || self.colour_shift_px.iter().any(|s| s.abs() > 20) {
            return Err(bad(
                "border_px",
                format!(
                    "border {:?} must be <= 1000 px, colour shift {:?} within 20 px",
                    self.border_px, self.colour_shift_px
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_block_starts_from_its_preset_and_keeps_what_it_sets() {
        let mut t: toml::Table = toml::from_str("preset = \"clean\"\nflying_pixels = 0.1\n").expect("toml");
        SensorSpec::complete(&mut t).expect("complete");
        let s: SensorSpec = t.try_into().expect("spec");
        assert_eq!(s, SensorSpec { flying_pixels: 0.1, ..SensorSpec::clean() });
        let mut empty = toml::Table::new();
        SensorSpec::complete(&mut empty).expect("complete");
        assert_eq!(empty.try_into::<SensorSpec>().expect("spec"), SensorSpec::default());
        let mut bad: toml::Table = toml::from_str("preset = \"kinect2\"\n").expect("toml");
        let e = SensorSpec::complete(&mut bad).expect_err("unknown");
        assert!(e.contains("kinect2") && e.contains("xtion, clean, d435"), "{e}");
        for p in SensorSpec::PRESETS {
            let s = SensorSpec::preset(p).expect("preset");
            assert!(s.check(&|k, m| format!("{k}: {m}")).is_ok(), "{p}");
        }
    }
}
