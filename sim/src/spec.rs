//! Scene specs (`scenes/*.toml`): the distribution a scene is drawn from.
//!
//! Ranges are `[lo, hi]` and drawn uniformly; every field has a default, so an empty file is the
//! default spec. Frames: the robot `base` (x forward, y left, z up); the table's long side is
//! along `y`, facing the robot.

use serde::Deserialize;

use crate::catalog::{Catalog, Rgb};
use crate::error::{Error, Result};

/// A closed range `[lo, hi]`.
pub type Range = [f64; 2];

/// Most scenes in one run (`count` in a spec, `--count`): a run keeps a line of its index per
/// scene in memory. Larger batches are sharded (`--shard i/N`).
pub const MAX_SCENES: usize = 1_000_000;

/// Table surface texture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TableTexture {
    /// Wood grain.
    Wood,
    /// A checked table cloth.
    Cloth,
    /// One colour with mild noise.
    Plain,
}

/// The table.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TableSpec {
    /// Extent along `x` (away from the robot), m.
    pub depth_m: Range,
    /// Extent along `y`, m.
    pub width_m: Range,
    /// Height of the top above the floor, m.
    pub height_m: Range,
    /// Textures to choose from.
    pub textures: Vec<TableTexture>,
    /// Colours to choose from (the texture's main colour).
    pub colors: Vec<Rgb>,
}

impl Default for TableSpec {
    fn default() -> Self {
        Self {
            depth_m: [0.7, 0.9],
            width_m: [1.2, 1.6],
            height_m: [0.72, 0.78],
            textures: vec![TableTexture::Wood, TableTexture::Cloth, TableTexture::Plain],
            colors: vec![
                Rgb([0x9a, 0x6a, 0x40]),
                Rgb([0xc8, 0xb8, 0x98]),
                Rgb([0x70, 0x80, 0x90]),
                Rgb([0xb0, 0x50, 0x40]),
            ],
        }
    }
}

/// The robot's head camera (an Xtion on a Tiago-like head).
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSpec {
    /// Height of the optical centre above the floor, m.
    pub height_m: Range,
    /// Tilt of the optical axis below the horizon, degrees (negative = down).
    pub tilt_deg: Range,
    /// Horizontal distance from the camera to the centre of the objects, m.
    pub distance_m: Range,
    /// Pan jitter about the direction to the objects, degrees.
    pub pan_jitter_deg: f64,
    /// Image size and intrinsics `[width, height]`, `[fx, fy, cx, cy]` (Xtion calibration).
    pub size_px: [u32; 2],
    /// `[fx, fy, cx, cy]`, pixels.
    pub intrinsics: [f64; 4],
}

impl Default for CameraSpec {
    fn default() -> Self {
        Self {
            height_m: [1.0, 1.4],
            tilt_deg: [-45.0, -35.0],
            distance_m: [0.5, 1.2],
            pan_jitter_deg: 6.0,
            size_px: [640, 480],
            intrinsics: [543.0, 543.5, 317.1, 255.9],
        }
    }
}

/// Which objects, how many, and how they may hide each other.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectsSpec {
    /// Objects per scene.
    pub count: usize,
    /// Names to draw from, without repetition; empty = the whole catalog; `["table1"]` = the
    /// paper's 12 Table 1 objects.
    pub pool: Vec<String>,
    /// Allowed visible fraction of every object from the robot camera (id buffer of the scene
    /// against the object rendered alone).
    pub visible_fraction: Range,
    /// At least this many objects must be partially occluded ...
    pub min_occluded: usize,
    /// ... that is, have a visible fraction below this.
    pub occluded_below: f64,
    /// Smallest gap between two objects' footprints, m (so that clustering can separate them).
    pub min_gap_m: f64,
    /// Size of the placement area (along `x`, along `y`), m, centred in front of the camera.
    pub area_m: [f64; 2],
    /// Probability of placing an object behind another one (as seen from the camera) rather
    /// than uniformly: makes occlusions common.
    pub behind_probability: f64,
    /// Keep layouts where an object tipped over.
    pub allow_tipping: bool,
}

impl Default for ObjectsSpec {
    fn default() -> Self {
        Self {
            count: 4,
            pool: Vec::new(),
            visible_fraction: [0.35, 1.0],
            min_occluded: 1,
            occluded_below: 0.9,
            min_gap_m: 0.025,
            area_m: [0.45, 0.6],
            behind_probability: 0.6,
            allow_tipping: false,
        }
    }
}

/// Lighting: one directional light (sun or ceiling lamp) plus ambient.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LightingSpec {
    /// Directional intensity.
    pub intensity: Range,
    /// Ambient intensity.
    pub ambient: Range,
    /// Light azimuth, degrees.
    pub azimuth_deg: Range,
    /// Light elevation above the table, degrees.
    pub elevation_deg: Range,
}

impl Default for LightingSpec {
    fn default() -> Self {
        Self { intensity: [0.6, 0.9], ambient: [0.3, 0.45], azimuth_deg: [0.0, 360.0], elevation_deg: [35.0, 80.0] }
    }
}

pub use crate::sensor::spec::SensorSpec;

/// `[sensor]`: the block's missing fields from its preset, then the block.
fn sensor_block<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<SensorSpec, D::Error> {
    use serde::de::Error as _;
    let mut table = toml::Table::deserialize(d)?;
    SensorSpec::complete(&mut table).map_err(D::Error::custom)?;
    table.try_into().map_err(D::Error::custom)
}

/// A scene spec.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneSpec {
    /// Name, for logs and errors.
    pub name: String,
    /// Seed of the first scene when the CLI gets no `--seed`.
    pub seed: u64,
    /// Scenes in the benchmark (the CLI's default `--count`).
    pub count: usize,
    /// Layout attempts per scene before giving up with an error.
    pub max_attempts: u32,
    /// The table.
    pub table: TableSpec,
    /// The camera.
    pub camera: CameraSpec,
    /// The objects.
    pub objects: ObjectsSpec,
    /// The light.
    pub lighting: LightingSpec,
    /// The sensor (a preset, fields overridden: [`SensorSpec`]).
    #[serde(deserialize_with = "sensor_block")]
    pub sensor: SensorSpec,
    /// The wearer of the glasses (trials, egocentric video, gaze).
    pub wearer: crate::wearer_spec::WearerSpec,
    /// The training dataset export.
    pub dataset: crate::dataset_spec::DatasetSpec,
    /// Objects on objects (none by default).
    pub stacks: crate::stacks::StacksSpec,
}

impl Default for SceneSpec {
    fn default() -> Self {
        Self {
            name: "default".into(),
            seed: 0,
            count: 10,
            max_attempts: 300,
            table: TableSpec::default(),
            camera: CameraSpec::default(),
            objects: ObjectsSpec::default(),
            lighting: LightingSpec::default(),
            sensor: SensorSpec::default(),
            wearer: crate::wearer_spec::WearerSpec::default(),
            dataset: crate::dataset_spec::DatasetSpec::default(),
            stacks: crate::stacks::StacksSpec::default(),
        }
    }
}

/// The spec embedded as `scenes/default.toml`.
pub const DEFAULT_SPEC: &str = include_str!("../../scenes/default.toml");
/// The training dataset spec, `scenes/dataset.toml`.
pub const DATASET_SPEC: &str = include_str!("../../scenes/dataset.toml");
/// The paper's §6.1 benchmark, `scenes/occlusion200.toml`.
pub const OCCLUSION200_SPEC: &str = include_str!("../../scenes/occlusion200.toml");
/// Objects on objects (issue 25), `scenes/stacked.toml`.
pub const STACKED_SPEC: &str = include_str!("../../scenes/stacked.toml");
/// Held-out objects among trained ones, `scenes/unseen.toml`.
pub const UNSEEN_SPEC: &str = include_str!("../../scenes/unseen.toml");

impl SceneSpec {
    /// Parse spec TOML; `file` names the source in errors. Checks ranges but not the catalog.
    pub fn parse(text: &str, file: &str) -> Result<Self> {
        let spec: SceneSpec =
            toml::from_str(text).map_err(|e| Error::Toml { file: file.to_string(), message: e.to_string() })?;
        spec.check(text, file)?;
        Ok(spec)
    }

    /// Read and parse a spec file.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn from_file(path: &std::path::Path) -> Result<Self> {
        let text =
            gazepick_core::base::file::read_text_capped(path, gazepick_core::base::file::MAX_TEXT_BYTES, "scene spec")?;
        Self::parse(&text, &path.display().to_string())
    }

    fn check(&self, text: &str, file: &str) -> Result<()> {
        // Line of a field: the first line that starts with its key inside its table, else the table.
        let line = |table: &str, key: &str| {
            let header = format!("[{table}]");
            let start = text.find(&header).unwrap_or(0);
            let rest = text.get(start..).unwrap_or("");
            let off = rest
                .lines()
                .scan(0usize, |acc, l| {
                    let here = *acc;
                    *acc += l.len() + 1;
                    Some((here, l))
                })
                .find(|(_, l)| l.trim_start().starts_with(key))
                .map_or(0, |(o, _)| o);
            crate::catalog::line_of(text, start + off)
        };
        let bad = |table: &str, key: &str, message: String| Error::Field {
            file: file.to_string(),
            line: line(table, key),
            field: format!("{table}.{key}"),
            message,
        };
        let range = |table: &str, key: &str, r: Range, lo: f64, hi: f64| -> Result<()> {
            if r.iter().all(|x| x.is_finite() && (lo..=hi).contains(x)) && r[0] <= r[1] {
                Ok(())
            } else {
                Err(bad(table, key, format!("{r:?} must be a range lo <= hi inside [{lo}, {hi}]")))
            }
        };
        if self.count > MAX_SCENES {
            let at = text.lines().position(|l| l.trim_start().starts_with("count")).map_or(0, |k| k + 1);
            return Err(Error::Field {
                file: file.to_string(),
                line: at,
                field: "count".into(),
                message: format!("{} scenes: at most {MAX_SCENES} in one run (shard larger batches)", self.count),
            });
        }
        let t = &self.table;
        range("table", "depth_m", t.depth_m, 0.3, 5.0)?;
        range("table", "width_m", t.width_m, 0.3, 5.0)?;
        range("table", "height_m", t.height_m, 0.3, 1.5)?;
        if t.textures.is_empty() || t.colors.is_empty() {
            return Err(bad("table", "textures", "textures and colors must not be empty".into()));
        }
        let c = &self.camera;
        range("camera", "height_m", c.height_m, 0.3, 3.0)?;
        range("camera", "tilt_deg", c.tilt_deg, -89.0, -5.0)?;
        range("camera", "distance_m", c.distance_m, 0.2, 5.0)?;
        if !(0.0..=45.0).contains(&c.pan_jitter_deg) {
            return Err(bad("camera", "pan_jitter_deg", format!("{} must be in [0, 45]", c.pan_jitter_deg)));
        }
        if !(16..=4096).contains(&c.size_px[0]) || !(16..=4096).contains(&c.size_px[1]) {
            return Err(bad("camera", "size_px", format!("{:?} must be 16..=4096 each", c.size_px)));
        }
        if !c.intrinsics.iter().all(|v| v.is_finite() && *v > 0.0) {
            return Err(bad("camera", "intrinsics", format!("{:?} must be positive", c.intrinsics)));
        }
        let o = &self.objects;
        if o.count > 32 {
            return Err(bad("objects", "count", format!("{} must be in 0..=32", o.count)));
        }
        range("objects", "visible_fraction", o.visible_fraction, 0.0, 1.0)?;
        if o.min_occluded > o.count {
            return Err(bad("objects", "min_occluded", format!("{} is more than count {}", o.min_occluded, o.count)));
        }
        if o.min_occluded > 0 && o.occluded_below <= o.visible_fraction[0] {
            return Err(bad(
                "objects",
                "occluded_below",
                format!(
                    "{} leaves no room for an occluded object: it must exceed visible_fraction's lower end {}",
                    o.occluded_below, o.visible_fraction[0]
                ),
            ));
        }
        if !(0.0..=0.5).contains(&o.min_gap_m) {
            return Err(bad("objects", "min_gap_m", format!("{} must be in [0, 0.5]", o.min_gap_m)));
        }
        if !o.area_m.iter().all(|v| v.is_finite() && (0.05..=5.0).contains(v)) {
            return Err(bad("objects", "area_m", format!("{:?} must be in [0.05, 5] m", o.area_m)));
        }
        if !(0.0..=1.0).contains(&o.behind_probability) {
            return Err(bad("objects", "behind_probability", format!("{} must be in [0, 1]", o.behind_probability)));
        }
        let l = &self.lighting;
        range("lighting", "intensity", l.intensity, 0.0, 4.0)?;
        range("lighting", "ambient", l.ambient, 0.0, 2.0)?;
        range("lighting", "azimuth_deg", l.azimuth_deg, -360.0, 720.0)?;
        range("lighting", "elevation_deg", l.elevation_deg, 5.0, 90.0)?;
        self.sensor.check(&|key, message| bad("sensor", key, message))?;
        self.wearer.check(&|key, message| bad("wearer", key, message))?;
        self.dataset.check(&|key, message| bad("dataset", key, message))?;
        self.stacks.check(&|key, message| bad("stacks", key, message), self.objects.count)?;
        if self.max_attempts == 0 || self.max_attempts > 100_000 {
            return Err(bad("", "max_attempts", format!("{} must be in 1..=100000", self.max_attempts)));
        }
        Ok(())
    }

    /// Which catalog objects may carry and be carried ([`crate::stacks::StackRoles::known`]).
    pub fn stack_roles(&self, catalog: &Catalog) -> crate::stacks::StackRoles {
        crate::stacks::StackRoles::known(&self.stacks, catalog)
    }

    /// The catalog indices this spec draws from, checked against the catalog; and the
    /// up-front impossibility checks (more objects than the pool, or than fit in the area).
    pub fn pool_indices(&self, catalog: &Catalog, file: &str) -> Result<Vec<usize>> {
        let pool: Vec<usize> = if self.objects.pool.is_empty() {
            (0..catalog.objects.len()).collect()
        } else if self.objects.pool == ["table1"] {
            (0..catalog.objects.len()).filter(|&i| catalog.objects.get(i).is_some_and(|o| o.table1)).collect()
        } else {
            self.objects
                .pool
                .iter()
                .map(|n| {
                    catalog.index_of(n).ok_or_else(|| Error::UnknownObject {
                        file: file.to_string(),
                        name: n.clone(),
                        known: catalog.names(),
                    })
                })
                .collect::<Result<_>>()?
        };
        crate::stacks::StackRoles::resolve(&self.stacks, catalog, file)?;
        if pool.len() < self.objects.count {
            return Err(Error::ImpossibleSpec {
                spec: self.name.clone(),
                reason: format!("objects.count {} but the pool holds only {} objects", self.objects.count, pool.len()),
            });
        }
        // Footprint discs (with the gap) of the `count` largest pool objects against the area.
        let mut radii: Vec<f64> = pool
            .iter()
            .filter_map(|&i| catalog.objects.get(i))
            .map(|o| o.footprint_radius_m() + 0.5 * self.objects.min_gap_m)
            .collect();
        radii.sort_by(|a, b| b.total_cmp(a));
        let need: f64 = radii.iter().rev().take(self.objects.count).map(|r| std::f64::consts::PI * r * r).sum();
        let have = self.objects.area_m[0] * self.objects.area_m[1];
        // Random sequential placement of discs stalls near 55 % coverage; demand the smallest
        // objects fit at that density.
        if need > 0.55 * have {
            return Err(Error::ImpossibleSpec {
                spec: self.name.clone(),
                reason: format!(
                    "{} objects need at least {:.3} m² of footprint (with gaps) but objects.area_m {:?} holds {:.3} m² (at 55 % packing {:.3})",
                    self.objects.count,
                    need,
                    self.objects.area_m,
                    have,
                    0.55 * have
                ),
            });
        }
        let table_min = [self.table.depth_m[0], self.table.width_m[0]];
        if self.objects.area_m[0] > table_min[0] || self.objects.area_m[1] > table_min[1] {
            return Err(Error::ImpossibleSpec {
                spec: self.name.clone(),
                reason: format!(
                    "objects.area_m {:?} is larger than the smallest table {:?}",
                    self.objects.area_m, table_min
                ),
            });
        }
        Ok(pool)
    }
}
