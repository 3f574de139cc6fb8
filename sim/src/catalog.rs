//! The object catalog (`scenes/catalog.toml`): shape, collider, mass and appearance of each object.
//!
//! Appearance is data, not code: a label is painted from bands, stripes, panels and rows of
//! glyph-like print on the object's side, a lid colour on its top and a different back. Texture
//! coordinates on the side: `side` is `"front"` (the `+y` half of the object, `omega` in `[0, pi]`),
//! `"back"` (`-y` half) or `"both"`; `u` in `[0, 1]` runs across that half (`0` at `+x`, for the
//! back `0` at `-x`), so on a box the broad face is `u` in `[0.25, 0.75]`; `v` runs from the
//! bottom (`0`) to the top (`1`) of the side.

use std::collections::BTreeSet;

use serde::{Deserialize, Deserializer};

use crate::error::{Error, Result};

/// An sRGB colour, written `"#rrggbb"` in TOML.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Rgb(pub [u8; 3]);

impl Rgb {
    /// Components in `[0, 1]`.
    pub fn to_f32(self) -> [f32; 3] {
        self.0.map(|c| f32::from(c) / 255.0)
    }
}

impl<'de> Deserialize<'de> for Rgb {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        parse_rgb(&s).ok_or_else(|| serde::de::Error::custom(format!("colour {s:?} is not \"#rrggbb\"")))
    }
}

fn parse_rgb(s: &str) -> Option<Rgb> {
    let hex = s.strip_prefix('#')?;
    if hex.len() != 6 || !hex.is_ascii() {
        return None;
    }
    let c = |i: usize| u8::from_str_radix(hex.get(i..i + 2)?, 16).ok();
    Some(Rgb([c(0)?, c(2)?, c(4)?]))
}

/// Which half of the side a label element is painted on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The `+y` half.
    Front,
    /// The `-y` half.
    Back,
    /// Both halves (wraps around).
    #[default]
    Both,
}

/// A horizontal band around the side.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Band {
    /// Bottom and top, `v` units.
    pub v: [f64; 2],
    /// Colour.
    pub color: Rgb,
    /// Where.
    #[serde(default)]
    pub side: Side,
}

/// Regular stripes inside a `u`/`v` window.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Stripes {
    /// Window, `u` units.
    #[serde(default = "full")]
    pub u: [f64; 2],
    /// Window, `v` units.
    pub v: [f64; 2],
    /// Number of stripes across the window.
    pub count: u32,
    /// Stripe width as a fraction of the period.
    #[serde(default = "half")]
    pub width: f64,
    /// `true`: vertical stripes (along `v`); `false`: horizontal.
    #[serde(default = "yes")]
    pub vertical: bool,
    /// Colour.
    pub color: Rgb,
    /// Where.
    #[serde(default)]
    pub side: Side,
}

/// Shape of a panel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PanelShape {
    /// Axis-aligned rectangle.
    #[default]
    Rect,
    /// Ellipse inscribed in the window.
    Ellipse,
}

/// A filled rectangle or ellipse (a logo, a window, a picture).
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Panel {
    /// Window, `u` units.
    pub u: [f64; 2],
    /// Window, `v` units.
    pub v: [f64; 2],
    /// Colour.
    pub color: Rgb,
    /// Rectangle or ellipse.
    #[serde(default)]
    pub shape: PanelShape,
    /// Where.
    #[serde(default = "front")]
    pub side: Side,
}

/// Rows of glyph-like print (random-width dark blocks with gaps, like text at a distance).
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Glyphs {
    /// Window, `u` units.
    pub u: [f64; 2],
    /// Window, `v` units.
    pub v: [f64; 2],
    /// Rows of print in the window.
    pub rows: u32,
    /// Colour.
    pub color: Rgb,
    /// Seed of the glyph pattern: the same seed prints the same "text".
    #[serde(default)]
    pub seed: u64,
    /// Where.
    #[serde(default = "front")]
    pub side: Side,
}

fn full() -> [f64; 2] {
    [0.0, 1.0]
}
fn half() -> f64 {
    0.5
}
fn yes() -> bool {
    true
}
fn front() -> Side {
    Side::Front
}

/// What an object looks like; painted in this order: base, back, bands, stripes, panels, glyphs.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Appearance {
    /// Colour of the side.
    pub base: Rgb,
    /// Colour of the back half's side, if it differs from `base`.
    #[serde(default)]
    pub back: Option<Rgb>,
    /// Colour of the top cap (lid); `base` if absent.
    #[serde(default)]
    pub lid: Option<Rgb>,
    /// Colour of the bottom cap; `base` if absent.
    #[serde(default)]
    pub bottom: Option<Rgb>,
    /// Bands around the side.
    #[serde(default, rename = "band")]
    pub bands: Vec<Band>,
    /// Stripes.
    #[serde(default, rename = "stripes")]
    pub stripes: Vec<Stripes>,
    /// Panels.
    #[serde(default, rename = "panel")]
    pub panels: Vec<Panel>,
    /// Glyph print.
    #[serde(default, rename = "glyphs")]
    pub glyphs: Vec<Glyphs>,
    /// Specular strength in `[0, 1]` (glossy print, glass, metal).
    #[serde(default = "gloss")]
    pub gloss: f64,
}

fn gloss() -> f64 {
    0.2
}

/// The physics collider of an object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Collider {
    /// Convex hull of a coarse mesh of the ground-truth superquadric (follows its shape).
    #[default]
    Hull,
    /// The superquadric's bounding box (for boxes with very small exponents).
    Box,
}

/// One object of the catalog.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectDef {
    /// Unique name (`cereal1`).
    pub name: String,
    /// Look-alike family (`cereal`, `milk`, `jam`), for reports.
    #[serde(default)]
    pub family: Option<String>,
    /// One of the paper's Table 1 objects.
    #[serde(default)]
    pub table1: bool,
    /// Ground-truth semi-axes `[a1, a2, a3]`, m, `a3` vertical.
    pub size_m: [f64; 3],
    /// Ground-truth exponents `[e1, e2]`.
    pub shape: [f64; 2],
    /// Mass, kg.
    pub mass_kg: f64,
    /// Coulomb friction coefficient.
    #[serde(default = "friction")]
    pub friction: f64,
    /// Physics collider (default: hull of the superquadric).
    #[serde(default)]
    pub collider: Collider,
    /// Appearance.
    pub appearance: Appearance,
}

fn friction() -> f64 {
    0.6
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CatalogFile {
    object: Vec<toml::Spanned<ObjectDef>>,
}

/// The catalog: objects in file order, names unique.
#[derive(Debug, Clone)]
pub struct Catalog {
    /// The objects.
    pub objects: Vec<ObjectDef>,
    /// Where it came from (a path or a label).
    pub source: String,
}

/// The catalog shipped in `scenes/catalog.toml`, embedded so that the CLI runs anywhere.
pub const DEFAULT_CATALOG: &str = include_str!("../../scenes/catalog.toml");

/// 1-based line of a byte offset.
pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    text.get(..offset).map_or(1, |t| t.bytes().filter(|&b| b == b'\n').count() + 1)
}

impl Catalog {
    /// The embedded default catalog.
    pub fn builtin() -> Result<Self> {
        Self::parse(DEFAULT_CATALOG, "scenes/catalog.toml")
    }

    /// Parse catalog TOML; `file` names the source in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self> {
        let parsed: CatalogFile =
            toml::from_str(text).map_err(|e| Error::Toml { file: file.to_string(), message: e.to_string() })?;
        let mut names = BTreeSet::new();
        let mut objects = Vec::with_capacity(parsed.object.len());
        for spanned in parsed.object {
            let line = line_of(text, spanned.span().start);
            let o = spanned.into_inner();
            let field = |f: &str, message: String| Error::Field {
                file: file.to_string(),
                line,
                field: format!("object.{}.{f}", o.name),
                message,
            };
            if o.name.is_empty() || !o.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
                return Err(field("name", format!("{:?} must be non-empty [A-Za-z0-9_-]", o.name)));
            }
            if !names.insert(o.name.clone()) {
                return Err(field("name", format!("{:?} appears twice", o.name)));
            }
            if !o.size_m.iter().all(|a| a.is_finite() && (0.005..=0.5).contains(a)) {
                return Err(field("size_m", format!("{:?} must be semi-axes in [0.005, 0.5] m", o.size_m)));
            }
            if !o.shape.iter().all(|e| e.is_finite() && (0.05..=1.0).contains(e)) {
                return Err(field("shape", format!("{:?} must be exponents in [0.05, 1.0] (convex)", o.shape)));
            }
            if !(o.mass_kg.is_finite() && (0.001..=20.0).contains(&o.mass_kg)) {
                return Err(field("mass_kg", format!("{} must be in [0.001, 20] kg", o.mass_kg)));
            }
            if !(o.friction.is_finite() && (0.0..=2.0).contains(&o.friction)) {
                return Err(field("friction", format!("{} must be in [0, 2]", o.friction)));
            }
            let a = &o.appearance;
            let unit = |r: &[f64; 2]| r.iter().all(|x| x.is_finite() && (0.0..=1.0).contains(x)) && r[0] < r[1];
            for (i, b) in a.bands.iter().enumerate() {
                if !unit(&b.v) {
                    return Err(field(
                        &format!("appearance.band[{i}].v"),
                        format!("{:?} must be 0 <= lo < hi <= 1", b.v),
                    ));
                }
            }
            for (i, s) in a.stripes.iter().enumerate() {
                if !unit(&s.u) || !unit(&s.v) {
                    return Err(field(&format!("appearance.stripes[{i}]"), "u and v must be 0 <= lo < hi <= 1".into()));
                }
                if s.count == 0 || s.count > 200 || !(0.0..=1.0).contains(&s.width) {
                    return Err(field(
                        &format!("appearance.stripes[{i}]"),
                        format!("count {} must be 1..=200 and width {} in [0, 1]", s.count, s.width),
                    ));
                }
            }
            for (i, p) in a.panels.iter().enumerate() {
                if !unit(&p.u) || !unit(&p.v) {
                    return Err(field(&format!("appearance.panel[{i}]"), "u and v must be 0 <= lo < hi <= 1".into()));
                }
            }
            for (i, g) in a.glyphs.iter().enumerate() {
                if !unit(&g.u) || !unit(&g.v) || g.rows == 0 || g.rows > 40 {
                    return Err(field(
                        &format!("appearance.glyphs[{i}]"),
                        format!("u, v must be 0 <= lo < hi <= 1 and rows {} in 1..=40", g.rows),
                    ));
                }
            }
            if !(0.0..=1.0).contains(&a.gloss) {
                return Err(field("appearance.gloss", format!("{} must be in [0, 1]", a.gloss)));
            }
            objects.push(o);
        }
        if objects.is_empty() {
            return Err(Error::Field {
                file: file.into(),
                line: 1,
                field: "object".into(),
                message: "no objects".into(),
            });
        }
        Ok(Self { objects, source: file.to_string() })
    }

    /// Read and parse a catalog file.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn from_file(path: &std::path::Path) -> Result<Self> {
        let text = gazepick_core::base::file::read_text_capped(
            path,
            gazepick_core::base::file::MAX_TEXT_BYTES,
            "object catalog",
        )?;
        Self::parse(&text, &path.display().to_string())
    }

    /// The object called `name`.
    pub fn get(&self, name: &str) -> Option<&ObjectDef> {
        self.objects.iter().find(|o| o.name == name)
    }

    /// Index of the object called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.objects.iter().position(|o| o.name == name)
    }

    /// All names, comma-separated (for error messages).
    pub fn names(&self) -> String {
        self.objects.iter().map(|o| o.name.as_str()).collect::<Vec<_>>().join(", ")
    }
}

impl ObjectDef {
    /// The ground-truth superquadric standing upright at `center_m` with yaw `yaw_rad`.
    pub fn superquadric(
        &self,
        center_m: glam::DVec3,
        rotation: glam::DQuat,
    ) -> gazepick_core::robot::superquadric::Superquadric {
        gazepick_core::robot::superquadric::Superquadric { size_m: self.size_m, shape: self.shape, center_m, rotation }
    }

    /// Radius of the footprint's bounding circle, m.
    pub fn footprint_radius_m(&self) -> f64 {
        self.size_m[0].hypot(self.size_m[1])
    }
}
