//! Scenes generated in the page: a spec (the parser `gazepick generate` uses) laid out by
//! rapier3d, rendered by the sim's wgpu renderer (WebGPU, or WebGL2 where the browser has no
//! WebGPU adapter), passed through the same sensor model, and handed to the demo as the robot
//! frame `gazepick generate` would have logged. Plain Rust, async where the GPU is awaited.

use gazepick_core::base::cloud::{DepthData, DepthImage};
use gazepick_core::io::log::RobotFrame;
use gazepick_core::io::ros2::{Header, Image, Time};
use gazepick_core::{Error, Result};
use gazepick_sim::catalog::Catalog;
use gazepick_sim::layout::scene_seed;
use gazepick_sim::names::{topics, GLASSES_FRAME, OPTICAL_FRAME};
use gazepick_sim::scene::{Scene, World};
use gazepick_sim::spec::{self as specs, SceneSpec};
use serde::Serialize;

/// The embedded specs the page offers by name (a spec's own TOML text is taken too).
pub const PAGE_SPECS: [(&str, &str); 5] = [
    ("default", specs::DEFAULT_SPEC),
    ("occlusion200", specs::OCCLUSION200_SPEC),
    ("stacked", specs::STACKED_SPEC),
    ("unseen", specs::UNSEEN_SPEC),
    ("dataset", specs::DATASET_SPEC),
];

/// The embedded spec named `name` ([`PAGE_SPECS`]); the error lists the known names.
pub fn embedded_spec(name: &str) -> Result<&'static str> {
    PAGE_SPECS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t).ok_or_else(|| {
        let known: Vec<&str> = PAGE_SPECS.iter().map(|(n, _)| *n).collect();
        Error::Run {
            input: format!("spec {name:?}"),
            message: format!("not an embedded spec (known: {})", known.join(", ")),
        }
    })
}

/// The stamp of a generated scene's robot frame: scene 0's of `gazepick generate` (1 s).
const STAMP_NS: i64 = 1_000_000_000;

fn sim_err(what: &str) -> impl Fn(gazepick_sim::Error) -> Error + '_ {
    move |e| Error::Run { input: what.to_string(), message: e.to_string() }
}

/// A spec by name ([`PAGE_SPECS`]) or, when `spec` is not one of them, parsed as TOML text;
/// `file` names it in the parser's errors.
pub fn page_spec(spec: &str, file: &str) -> Result<SceneSpec> {
    let text = embedded_spec(spec).unwrap_or(spec);
    SceneSpec::parse(text, file).map_err(sim_err(file))
}

/// The TOML text of the page's spec panel: the embedded spec `base` ([`PAGE_SPECS`]) with each
/// `(dotted key, value)` of `overrides` set (`objects.count`, `table.textures`, ...). The text
/// goes to the parser as it is, so a value the spec does not allow gets the parser's error.
pub fn spec_text(base: &str, overrides: &[(String, toml::Value)]) -> Result<String> {
    let bad = |message: String| Error::Run { input: format!("spec {base:?}"), message };
    let text = embedded_spec(base)?;
    let mut table: toml::Table = text.parse().map_err(|e| bad(format!("{e}")))?;
    for (key, value) in overrides {
        let mut parts: Vec<&str> = key.split('.').collect();
        let Some(last) = parts.pop().filter(|l| !l.is_empty()) else {
            return Err(bad(format!("override key {key:?}: empty")));
        };
        let mut at = &mut table;
        for part in parts {
            let entry = at.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
            at = entry.as_table_mut().ok_or_else(|| bad(format!("override key {key:?}: {part:?} is not a table")))?;
        }
        at.insert(last.to_string(), value.clone());
    }
    toml::to_string(&table).map_err(|e| bad(format!("{e}")))
}

/// A seed as the page's seed box holds it: a decimal `u64` (a JS number cannot hold them all).
pub fn parse_seed(text: &str) -> Result<u64> {
    text.trim().parse().map_err(|e| Error::Run {
        input: "seed".into(),
        message: format!("{text:?} is not a seed (a whole number 0..=18446744073709551615): {e}"),
    })
}

/// The renderer and the catalog's meshes and label textures, made once per page.
pub async fn world() -> Result<World> {
    let catalog = Catalog::builtin().map_err(sim_err("catalog"))?;
    World::new_async(catalog).await.map_err(sim_err("renderer"))
}

/// Scene `index` of `spec` from the first seed `seed`: the scene `gazepick generate --spec ...
/// --seed seed` writes as `scene_{index}`.
pub async fn generate(world: &mut World, spec: &SceneSpec, seed: u64, index: u64) -> Result<Scene> {
    let what = format!("{} seed {seed}", spec.name);
    let pool = spec.pool_indices(&world.catalog, &spec.name).map_err(sim_err(&what))?;
    world.generate_async(spec, &pool, scene_seed(seed, index)).await.map_err(sim_err(&what))
}

/// The robot frame a log of `scene` carries: sensor depth (`16UC1`) and RGB, registered, the
/// camera's true pose (the log's static TF).
pub fn robot_frame(scene: &Scene) -> Result<RobotFrame> {
    let camera = scene.layout.camera;
    let (w, h) = (camera.width_px, camera.height_px);
    let depth = DepthImage::new(w, h, DepthData::Millimetres(scene.depth_mm.clone()))?;
    let header = Header { stamp: Time::from_ns(STAMP_NS), frame_id: OPTICAL_FRAME.into() };
    let rgb = Image::rgb8(header, w, h, scene.rgb.clone());
    Ok(RobotFrame {
        stamp_ns: STAMP_NS,
        depth,
        camera,
        frame_id: OPTICAL_FRAME.into(),
        base_from_camera: Some(scene.layout.base_from_camera),
        rgb: Some(rgb),
        rgb_camera: None,
        base_from_rgb: None,
        topic: topics::DEPTH.into(),
    })
}

/// What the page shows of a generated scene and the browser test compares with the native run.
#[derive(Debug, Clone, Serialize)]
pub struct GeneratedSummary {
    /// Spec name.
    pub spec: String,
    /// The scene's own seed (`scene_seed(seed, index)`), decimal (JS numbers cannot hold it).
    pub scene_seed: String,
    /// Layout attempts until every constraint held.
    pub attempts: u32,
    /// The settled poses' hash (`gazepick generate`'s `pose_hash`).
    pub pose_hash: String,
    /// The id image's hash (`id_hash`): equal only where the rasterisers agree on every pixel.
    pub id_hash: String,
    /// Image size, px.
    pub size_px: [u32; 2],
    /// The objects: id in the id image, name, visible share.
    pub objects: Vec<GeneratedObject>,
    /// The renderer's adapter.
    pub adapter: String,
}

/// One object of a [`GeneratedSummary`].
#[derive(Debug, Clone, Serialize)]
pub struct GeneratedObject {
    /// Id in the id image.
    pub id: u32,
    /// Catalog name.
    pub name: String,
    /// Share of its unoccluded silhouette seen.
    pub visible_fraction: f64,
    /// The object it stands on (id), if any.
    pub supported_by: Option<u32>,
    /// Its true centre in `base`, m.
    pub center_m: [f64; 3],
}

/// The summary of `scene`, rendered on `adapter`.
pub fn summary(scene: &Scene, adapter: &str) -> GeneratedSummary {
    let t = &scene.truth;
    GeneratedSummary {
        spec: t.spec.clone(),
        scene_seed: t.seed.to_string(),
        attempts: t.attempts,
        pose_hash: t.pose_hash.clone(),
        id_hash: t.id_hash.clone(),
        size_px: t.size_px,
        objects: t
            .objects
            .iter()
            .map(|o| GeneratedObject {
                id: o.id,
                name: o.name.clone(),
                visible_fraction: o.visible_fraction,
                supported_by: o.supported_by,
                center_m: o.superquadric.center_m.to_array(),
            })
            .collect(),
        adapter: adapter.to_string(),
    }
}

/// The wearer's view of a generated scene: one glasses frame in the middle of a planned dwell.
#[derive(Debug, Clone)]
pub struct WearerView {
    /// The trial (standing point, head path, the object looked at, the gaze with truth).
    pub trial: gazepick_sim::wearer::Trial,
    /// The frame's stamp, ns.
    pub stamp_ns: i64,
    /// The rendered frame (RGB and instance ids at the stamp).
    pub frame: gazepick_sim::egocam::EgoFrame,
}

/// The wearer of `scene` (`spec`'s `[wearer]`) looking at `target` (`None`: the object `gazepick
/// generate --wearer` draws), standing at `azimuth_deg` round the table (`None`: drawn from the
/// spec's range): the trial `generate` plans, and its frame nearest the dwell's middle rendered
/// through `ego` (the spec's glasses camera, [`egocam`]: lens distortion, motion blur, sensor
/// response).
pub async fn wearer_view(
    world: &mut World,
    ego: &gazepick_sim::egocam::Egocam,
    scene: &Scene,
    spec: &SceneSpec,
    target: Option<usize>,
    azimuth_deg: Option<f64>,
) -> Result<WearerView> {
    use gazepick_sim::egocam::{EgoOptions, Shot};
    use gazepick_sim::wearer::{frame_noise_seed, plan_trial, trial_seed, SceneRays};
    let what = format!("{} scene {}: the wearer", spec.name, scene.truth.seed);
    let n = scene.layout.objects.len();
    let target = match target {
        Some(t) if t >= n => {
            return Err(Error::Run { input: what, message: format!("object {t}: the scene holds {n}") })
        }
        Some(t) => t,
        None => gazepick_sim::wearer::drawn_target(scene.truth.seed, n).ok_or_else(|| Error::Run {
            input: what.clone(),
            message: "the scene holds no object to look at".into(),
        })?,
    };
    let mut wearer = spec.wearer.clone();
    if let Some(a) = azimuth_deg {
        wearer.azimuth_deg = [a, a];
    }
    let object_id = scene.truth.objects.get(target).map_or(0, |o| o.id);
    let rays = SceneRays::new(&scene.layout, &world.assets).map_err(sim_err(&what))?;
    let seed = trial_seed(scene.truth.seed, object_id, 0);
    let trial =
        plan_trial(&scene.layout, &world.catalog, &rays, target, &wearer, seed, STAMP_NS).map_err(sim_err(&what))?;
    let (j, stamp_ns) = trial
        .dwell_middle_frame()
        .ok_or_else(|| Error::Run { input: what.clone(), message: "the trial has no frame".into() })?;
    let options =
        EgoOptions { max_subframes: wearer.max_subframes, rgb_noise: wearer.rgb_noise, ..EgoOptions::default() };
    let shot = Shot {
        layout: &scene.layout,
        trial: &trial,
        stamp_ns,
        region: None,
        noise_seed: frame_noise_seed(trial.seed, j),
    };
    if ego.camera != trial.camera {
        let message = format!("the egocentric camera is not the {} profile's", spec.wearer.profile.name());
        return Err(Error::Run { input: what, message });
    }
    let frame = ego.render_async(world, &shot, &options).await.map_err(sim_err(&what))?;
    Ok(WearerView { trial, stamp_ns, frame })
}

/// The egocentric camera of `spec`'s glasses (its per-pixel ray table: made once, reused for every
/// wearer's view of that profile).
pub fn egocam(spec: &SceneSpec) -> gazepick_sim::egocam::Egocam {
    gazepick_sim::egocam::Egocam::new(spec.wearer.profile.camera())
}

/// The glasses side a log of `view` carries, reduced to its one frame (no recorded gaze: the
/// visitor's pointer is the gaze).
pub fn glasses_log(view: &WearerView) -> gazepick_core::io::log::GlassesLog {
    use gazepick_core::io::log::{GlassesFrame, GlassesLog};
    let (w, h) = (view.frame.width_px, view.frame.height_px);
    let header = Header { stamp: Time::from_ns(view.stamp_ns), frame_id: GLASSES_FRAME.into() };
    let image = Image::rgb8(header, w, h, view.frame.rgb.clone());
    GlassesLog {
        image_topic: topics::GLASSES_IMAGE.into(),
        gaze_topic: topics::GAZE.into(),
        frame_id: GLASSES_FRAME.into(),
        camera: view.trial.camera,
        frames: vec![GlassesFrame::raw(view.stamp_ns, image)],
        gaze: Vec::new(),
    }
}
