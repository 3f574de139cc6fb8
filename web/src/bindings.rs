//! The page's JavaScript API: wasm-bindgen classes and functions over [`crate::demo::Demo`] and
//! the core's embedder. Glue only.

use crate::demo::Demo;
use crate::recording;
use gazepick_core::base::image::RgbImage;
use gazepick_core::matching::choice::EmbedderKind;
use gazepick_core::matching::embed::{CropView, Embedder};
use gazepick_core::matching::onnx::{ModelCard, OnnxEmbedder};
use wasm_bindgen::prelude::*;

fn js_err(e: impl std::fmt::Display) -> JsError {
    JsError::new(&e.to_string())
}

/// The network from its ONNX bytes and card (JSON text), as every binding loads it.
fn network(onnx: &[u8], card_json: &str) -> Result<OnnxEmbedder, JsError> {
    let card = ModelCard::from_json(card_json, "model card").map_err(js_err)?;
    OnnxEmbedder::from_bytes(onnx, card, "model").map_err(js_err)
}

/// The Siamese network branch, run by tract in wasm32.
#[wasm_bindgen]
#[derive(Debug)]
pub struct WebEmbedder {
    inner: OnnxEmbedder,
}

#[wasm_bindgen]
impl WebEmbedder {
    /// Load a model from its ONNX bytes and its card (JSON text).
    #[wasm_bindgen(constructor)]
    pub fn new(onnx: &[u8], card_json: &str) -> Result<WebEmbedder, JsError> {
        Ok(Self { inner: network(onnx, card_json)? })
    }

    /// Embedding length.
    pub fn dim(&self) -> usize {
        self.inner.dim()
    }

    /// Side of the network input, px.
    #[wasm_bindgen(js_name = inputPx)]
    pub fn input_px(&self) -> u32 {
        self.inner.card().input_px
    }

    /// The card's threshold (squared distance).
    pub fn threshold(&self) -> f32 {
        self.inner.card().threshold
    }

    /// Embed an RGB crop (`width * height * 3` bytes, row-major).
    #[wasm_bindgen(js_name = embedRgb)]
    pub fn embed_rgb(&self, width: u32, height: u32, rgb: Vec<u8>) -> Result<Vec<f32>, JsError> {
        let image = RgbImage::new(width, height, rgb).map_err(js_err)?;
        self.inner.embed(CropView::whole(&image)).map_err(js_err)
    }

    /// Embed a PNG crop.
    #[wasm_bindgen(js_name = embedPng)]
    pub fn embed_png(&self, png: &[u8]) -> Result<Vec<f32>, JsError> {
        let image = gazepick_core::io::log::rgb_from_compressed(png, "png").map_err(js_err)?;
        self.embed_rgb(image.width_px, image.height_px, image.data)
    }

    /// Run the graph on prepared inputs (`n x 3 x S x S`, as `crop_tensor` makes them).
    #[wasm_bindgen(js_name = runTensor)]
    pub fn run_tensor(&self, input: &[f32], n: usize) -> Result<Vec<f32>, JsError> {
        self.inner.run_tensor(input, n).map_err(js_err)
    }
}

/// Milliseconds on the page's clock (`performance.now()`, in browsers and node).
#[wasm_bindgen]
extern "C" {
    #[wasm_bindgen(js_namespace = performance, js_name = now)]
    fn performance_now() -> f64;
}

fn clock() -> Box<dyn Fn() -> f64> {
    Box::new(performance_now)
}

fn json(v: &impl serde::Serialize) -> Result<String, JsError> {
    serde_json::to_string(v).map_err(js_err)
}

/// An image for a canvas: size and RGBA bytes.
#[wasm_bindgen]
#[derive(Debug)]
pub struct Rgba {
    width: u32,
    height: u32,
    data: Vec<u8>,
}

#[wasm_bindgen]
impl Rgba {
    /// Width, px.
    #[wasm_bindgen(getter)]
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Height, px.
    #[wasm_bindgen(getter)]
    pub fn height(&self) -> u32 {
        self.height
    }
    /// RGBA bytes, row-major (for `new ImageData`).
    #[wasm_bindgen(getter)]
    pub fn data(&self) -> Vec<u8> {
        self.data.clone()
    }
}

/// The browser demo: load a log, gaze with the pointer, read the answers (JSON strings).
#[wasm_bindgen]
#[derive(Debug)]
pub struct WebDemo {
    inner: Demo,
}

#[wasm_bindgen]
impl WebDemo {
    /// A demo with the network (ONNX bytes and card JSON); empty bytes: the baseline only.
    #[wasm_bindgen(constructor)]
    pub fn new(onnx: &[u8], card_json: &str) -> Result<WebDemo, JsError> {
        let network = if onnx.is_empty() { None } else { Some(network(onnx, card_json)?) };
        Ok(Self { inner: Demo::new(network, clock()) })
    }

    /// A demo that will match with the network, loaded later by [`WebDemo::set_network`]: the
    /// page draws its first scene meanwhile. Loads are deferred ([`WebDemo::set_defer_replay`]):
    /// [`WebDemo::replay_recorded`] embeds the robot view and replays the recorded gaze.
    #[wasm_bindgen(js_name = awaitingNetwork)]
    pub fn awaiting_network() -> WebDemo {
        Self { inner: Demo::awaiting_network(clock()) }
    }

    /// Load the network (ONNX bytes and card JSON: tract parses and optimises it, the page's
    /// longest step at start-up).
    #[wasm_bindgen(js_name = setNetwork)]
    pub fn set_network(&mut self, onnx: &[u8], card_json: &str) -> Result<(), JsError> {
        self.inner.set_network(network(onnx, card_json)?);
        Ok(())
    }

    /// Load an MCAP log; the summary (estimate, objects, replay of the recorded gaze, truth) as
    /// JSON. On error the previous log stays loaded.
    pub fn load(&mut self, bytes: &[u8], name: &str) -> Result<String, JsError> {
        json(self.inner.load(bytes, name).map_err(js_err)?)
    }

    /// The last summary, JSON.
    pub fn summary(&self) -> Result<String, JsError> {
        json(self.inner.summary().map_err(js_err)?)
    }

    /// Switch embedder, by the CLI's `--embedder` names (`onnx` or `colour-texture`); the
    /// summary's replay is redone.
    #[wasm_bindgen(js_name = setEmbedder)]
    pub fn set_embedder(&mut self, name: &str) -> Result<(), JsError> {
        let which = EmbedderKind::parse(name).map_err(js_err)?;
        self.inner.set_embedder(which).map_err(js_err)
    }

    /// The embedder in use (`onnx` or `colour-texture`).
    pub fn embedder(&self) -> String {
        self.inner.which().name().into()
    }

    /// Loads leave embedding the robot view and replaying the log's recorded gaze to
    /// [`WebDemo::replay_recorded`], so the page draws the scene first.
    #[wasm_bindgen(js_name = setDeferReplay)]
    pub fn set_defer_replay(&mut self, on: bool) {
        self.inner.set_defer_replay(on);
    }

    /// Finish a deferred load: embed the robot view (a wearer's input) and replay the log's
    /// recorded gaze: the summary JSON with both.
    #[wasm_bindgen(js_name = replayRecorded)]
    pub fn replay_recorded(&mut self) -> Result<String, JsError> {
        json(self.inner.replay_recorded().map_err(js_err)?)
    }

    /// Split stacked clusters (as `gazepick run --split-stacks`) from the next `load` on.
    #[wasm_bindgen(js_name = setSplitStacks)]
    pub fn set_split_stacks(&mut self, on: bool) {
        self.inner.set_split_stacks(on);
    }

    /// Whether stacked clusters are split.
    #[wasm_bindgen(js_name = splitStacks)]
    pub fn split_stacks(&self) -> bool {
        self.inner.split_stacks()
    }

    /// Show glasses frame `k`.
    #[wasm_bindgen(js_name = showFrame)]
    pub fn show_frame(&mut self, k: usize) -> Result<(), JsError> {
        self.inner.show_frame(k).map_err(js_err)
    }

    /// The glasses frame shown.
    pub fn frame(&self) -> Result<usize, JsError> {
        self.inner.frame().map_err(js_err)
    }

    /// Gaze at `(x, y)` px of the shown frame now (a click); the answer as JSON.
    #[wasm_bindgen(js_name = gazeAt)]
    pub fn gaze_at(&mut self, x: f64, y: f64) -> Result<String, JsError> {
        json(&self.inner.gaze_at(x, y).map_err(js_err)?)
    }

    /// A pointer sample (`t_ms` on the page clock, px of the shown frame); the answer as JSON
    /// when the dwell trigger fires, else `undefined`.
    pub fn pointer(&mut self, t_ms: f64, x: f64, y: f64) -> Result<Option<String>, JsError> {
        self.inner.pointer(t_ms, x, y).map_err(js_err)?.map(|a| json(&a)).transpose()
    }

    /// The robot object at pixel `(u, v)` of the robot view (mask, else box), or none.
    pub fn pick(&self, u: f64, v: f64) -> Result<Option<u32>, JsError> {
        Ok(self.inner.pick(u, v).map_err(js_err)?.map(|i| i as u32))
    }

    /// A glasses recording dropped as its files, concatenated in `data` (`names[i]` holds the
    /// next `sizes[i]` bytes): a Neon native recording or a Pupil Cloud export; JSON
    /// [`recording::RecordingSummary`]. The loaded log stays.
    pub fn recording(&self, names: Vec<String>, sizes: Vec<u32>, data: &[u8]) -> Result<String, JsError> {
        let total: u64 = sizes.iter().map(|&s| u64::from(s)).sum();
        if names.len() != sizes.len() || total != data.len() as u64 {
            return Err(JsError::new(&format!(
                "{} names, {} sizes summing to {total} bytes, {} bytes of data: they must agree",
                names.len(),
                sizes.len(),
                data.len()
            )));
        }
        let mut files = std::collections::BTreeMap::new();
        let mut at = 0usize;
        for (name, size) in names.into_iter().zip(sizes) {
            let end = at + size as usize;
            files.insert(name, &data[at..end]);
            at = end;
        }
        json(&recording::recording_summary(&files, self.inner.dwell_options()).map_err(js_err)?)
    }

    /// The robot colour image, masks tinted when `masks`.
    #[wasm_bindgen(js_name = robotImage)]
    pub fn robot_image(&self, masks: bool) -> Result<Rgba, JsError> {
        let s = self.inner.summary().map_err(js_err)?;
        let [width, height] = s.robot_px;
        Ok(Rgba { width, height, data: self.inner.robot_rgba(masks).map_err(js_err)? })
    }

    /// The robot depth, colour-mapped.
    #[wasm_bindgen(js_name = depthImage)]
    pub fn depth_image(&self) -> Result<Rgba, JsError> {
        let (width, height, data) = self.inner.depth_rgba().map_err(js_err)?;
        Ok(Rgba { width, height, data })
    }

    /// The glasses frame shown.
    #[wasm_bindgen(js_name = glassesImage)]
    pub fn glasses_image(&self) -> Result<Rgba, JsError> {
        let s = self.inner.summary().map_err(js_err)?;
        let [width, height] = s.glasses_px;
        Ok(Rgba { width, height, data: self.inner.glasses_rgba().map_err(js_err)? })
    }

    /// Robot crop `i`, masked or plain.
    #[wasm_bindgen(js_name = cropImage)]
    pub fn crop_image(&self, i: usize, masked: bool) -> Result<Rgba, JsError> {
        let (width, height, data) = self.inner.crop_rgba(i, masked).map_err(js_err)?;
        Ok(Rgba { width, height, data })
    }

    /// Object ids of the robot crops, in order.
    #[wasm_bindgen(js_name = cropIds)]
    pub fn crop_ids(&self) -> Result<Vec<u32>, JsError> {
        Ok(self.inner.crop_ids().map_err(js_err)?.into_iter().map(|i| i as u32).collect())
    }
}

/// The settled layout of scene `index` of an embedded spec (`crate::generated::PAGE_SPECS`:
/// `default`, `occlusion200`, `stacked`, `unseen`, `dataset`) whose first seed is `seed`, replayed to attempt `attempt` (the scene's
/// `truth.attempts`) by rapier3d in wasm: its pose hash (hex), to compare with the native scene's
/// (`gazepick generate`'s `pose_hash`).
#[wasm_bindgen(js_name = layoutPoseHash)]
pub fn layout_pose_hash(spec: &str, seed: u32, index: u32, attempt: u32) -> Result<String, JsError> {
    use gazepick_sim::{catalog::Catalog, layout, spec as specs};
    let text = crate::generated::embedded_spec(spec).map_err(js_err)?;
    let catalog = Catalog::builtin().map_err(js_err)?;
    let spec = specs::SceneSpec::parse(text, spec).map_err(js_err)?;
    let pool = spec.pool_indices(&catalog, "spec").map_err(js_err)?;
    let assets = layout::build_assets(&catalog);
    let seed = layout::scene_seed(u64::from(seed), u64::from(index));
    let l = layout::replay_attempt(&spec, &catalog, &assets, &pool, seed, attempt)
        .map_err(|r| JsError::new(&format!("scene seed {seed}, attempt {attempt}: rejected ({})", r.name())))?;
    Ok(format!("{:016x}", layout::pose_hash(&l)))
}

/// The object colours of the page (`#rrggbb`), the core's palette (the masks' tints use it too).
#[wasm_bindgen]
pub fn palette() -> Vec<String> {
    gazepick_core::robot::project::PALETTE.iter().map(|[r, g, b]| format!("#{r:02x}{g:02x}{b:02x}")).collect()
}

/// The renderer and the catalog's assets in the page: scenes generated for any seed and spec,
/// as `gazepick generate` makes them. `WebWorld.create()` resolves to one.
#[wasm_bindgen]
#[derive(Debug)]
pub struct WebWorld {
    /// `None` while a scene is being generated (taken out, not borrowed across the awaits).
    inner: std::rc::Rc<std::cell::RefCell<Option<gazepick_sim::scene::World>>>,
    adapter: String,
    /// The last glasses profile's egocentric camera (its ray table), reused while it fits.
    egocam: std::rc::Rc<std::cell::RefCell<Option<std::rc::Rc<gazepick_sim::egocam::Egocam>>>>,
}

#[wasm_bindgen]
impl WebWorld {
    /// The GPU (WebGPU where the browser gives an adapter, else WebGL2) and the catalog uploaded.
    pub async fn create() -> Result<WebWorld, JsError> {
        let world = crate::generated::world().await.map_err(js_err)?;
        let adapter = world.renderer.adapter.clone();
        let inner = std::rc::Rc::new(std::cell::RefCell::new(Some(world)));
        Ok(Self { inner, adapter, egocam: Default::default() })
    }

    /// The renderer's adapter: name, backend, driver.
    pub fn adapter(&self) -> String {
        self.adapter.clone()
    }

    /// Scene `index` of `spec` (a name: `default`, `occlusion200`, `stacked`, `unseen`; or a
    /// spec's TOML text) from the first seed `seed` (decimal text: a `u64`): a promise of a
    /// [`WebScene`]. One at a time (a second call while one runs is refused).
    pub fn generate(&self, spec: String, seed: String, index: u32) -> js_sys::Promise {
        let world = self.inner.clone();
        let adapter = self.adapter.clone();
        wasm_bindgen_futures::future_to_promise(async move {
            let to_js = |e: gazepick_core::Error| JsValue::from(js_err(e));
            let spec = crate::generated::page_spec(&spec, "the page's spec").map_err(to_js)?;
            let seed = crate::generated::parse_seed(&seed).map_err(to_js)?;
            let busy = || JsValue::from(JsError::new("a scene is being generated"));
            let mut taken = world.borrow_mut().take().ok_or_else(busy)?;
            let scene = crate::generated::generate(&mut taken, &spec, seed, u64::from(index)).await;
            *world.borrow_mut() = Some(taken);
            let scene = scene.map_err(to_js)?;
            Ok(JsValue::from(WebScene { scene, adapter }))
        })
    }
}

#[wasm_bindgen]
impl WebWorld {
    /// The wearer's view of `scene` (a promise of a [`WebWearer`]): the wearer of `spec` (name or
    /// TOML, as [`WebWorld::generate`]) standing at `azimuth_deg` round the table (undefined:
    /// drawn from the spec), looking at object `target` (undefined: the one `gazepick generate
    /// --wearer` draws); the frame in the middle of the dwell.
    #[wasm_bindgen(js_name = wearerView)]
    pub fn wearer_view(
        &self,
        scene: &WebScene,
        spec: String,
        azimuth_deg: Option<f64>,
        target: Option<u32>,
    ) -> js_sys::Promise {
        let (world, cache) = (self.inner.clone(), self.egocam.clone());
        let scene = scene.scene.clone();
        wasm_bindgen_futures::future_to_promise(async move {
            let to_js = |e: gazepick_core::Error| JsValue::from(js_err(e));
            let spec = crate::generated::page_spec(&spec, "the page's spec").map_err(to_js)?;
            let camera = spec.wearer.profile.camera();
            let ego = match cache.borrow().clone() {
                Some(e) if e.camera == camera => e,
                _ => std::rc::Rc::new(crate::generated::egocam(&spec)),
            };
            *cache.borrow_mut() = Some(ego.clone());
            let busy = || JsValue::from(JsError::new("a scene is being generated"));
            let mut taken = world.borrow_mut().take().ok_or_else(busy)?;
            let target = target.map(|t| t as usize);
            let view = crate::generated::wearer_view(&mut taken, &ego, &scene, &spec, target, azimuth_deg).await;
            *world.borrow_mut() = Some(taken);
            Ok(JsValue::from(WebWearer { view: view.map_err(to_js)? }))
        })
    }
}

/// The wearer's view of a generated scene: the trial and its frame.
#[wasm_bindgen]
#[derive(Debug)]
pub struct WebWearer {
    view: crate::generated::WearerView,
}

#[wasm_bindgen]
impl WebWearer {
    /// The trial in short, JSON: `target`, `target_name`, `azimuth_deg`, `stamp_ns`, `size_px`,
    /// `positions_tried`, `subframes`.
    pub fn summary(&self) -> Result<String, JsError> {
        let (t, f) = (&self.view.trial, &self.view.frame);
        json(&serde_json::json!({
            "target": t.target, "target_name": t.target_name, "azimuth_deg": t.azimuth_deg,
            "stamp_ns": self.view.stamp_ns, "size_px": [f.width_px, f.height_px],
            "positions_tried": t.positions_tried, "subframes": f.subframes,
        }))
    }

    /// The frame's instance ids at its stamp (row-major; object `k` is `k + 1`): the truth under
    /// the pointer.
    pub fn ids(&self) -> Vec<u32> {
        self.view.frame.ids.clone()
    }

    /// The frame's RGB, 8 bits a channel, row-major (lens, motion and sensor response applied;
    /// not JPEG-coded): what `generate --wearer --clean-renders` writes as `_wearer_rgb.u8`.
    pub fn rgb(&self) -> Vec<u8> {
        self.view.frame.rgb.clone()
    }
}

/// A scene generated in the page: its truth and clean renders (what the browser test compares
/// with the native renderer's) and the sensor images the demo estimates from.
#[wasm_bindgen]
#[derive(Debug)]
pub struct WebScene {
    scene: gazepick_sim::scene::Scene,
    adapter: String,
}

#[wasm_bindgen]
impl WebScene {
    /// Seeds, hashes, objects and the adapter, JSON.
    pub fn summary(&self) -> Result<String, JsError> {
        json(&crate::generated::summary(&self.scene, &self.adapter))
    }

    /// The clean id image (row-major): 0 nothing, `k + 1` object `k`, 0xffff table, 0xfffe room.
    pub fn ids(&self) -> Vec<u32> {
        self.scene.frame.ids.clone()
    }

    /// The clean depth along the optical axis, m (0 where nothing was drawn).
    #[wasm_bindgen(js_name = depthM)]
    pub fn depth_m(&self) -> Vec<f32> {
        self.scene.frame.depth_m.clone()
    }

    /// The clean RGB8.
    pub fn rgb(&self) -> Vec<u8> {
        self.scene.frame.rgb.clone()
    }

    /// The sensor's depth, `16UC1` mm (0 invalid), as the log would carry it.
    #[wasm_bindgen(js_name = sensorDepthMm)]
    pub fn sensor_depth_mm(&self) -> Vec<u16> {
        self.scene.depth_mm.clone()
    }
}

/// The spec panel's TOML: the embedded spec `base` with the overrides of `overrides_json` (an
/// object of dotted keys, e.g. `{"objects.count": 5, "table.textures": ["wood"]}`) set.
#[wasm_bindgen(js_name = specText)]
pub fn spec_text(base: &str, overrides_json: &str) -> Result<String, JsError> {
    let map: serde_json::Map<String, serde_json::Value> = serde_json::from_str(overrides_json).map_err(js_err)?;
    let overrides = map
        .into_iter()
        .map(|(k, v)| Ok((k.clone(), toml::Value::try_from(v).map_err(|e| JsError::new(&format!("{k}: {e}")))?)))
        .collect::<Result<Vec<_>, JsError>>()?;
    crate::generated::spec_text(base, &overrides).map_err(js_err)
}

#[wasm_bindgen]
impl WebDemo {
    /// Load a scene generated in the page (robot side): the summary JSON, as [`WebDemo::load`].
    #[wasm_bindgen(js_name = loadGenerated)]
    pub fn load_generated(&mut self, scene: &WebScene, name: &str) -> Result<String, JsError> {
        let frame = crate::generated::robot_frame(&scene.scene).map_err(js_err)?;
        json(self.inner.load_generated(frame, None, name).map_err(js_err)?)
    }

    /// [`WebDemo::load_generated`] with the wearer's view of the scene: the pointer on it is the
    /// gaze (dwell trigger), as on a log's.
    #[wasm_bindgen(js_name = loadGeneratedWithWearer)]
    pub fn load_generated_with_wearer(
        &mut self,
        scene: &WebScene,
        wearer: &WebWearer,
        name: &str,
    ) -> Result<String, JsError> {
        let frame = crate::generated::robot_frame(&scene.scene).map_err(js_err)?;
        let glasses = crate::generated::glasses_log(&wearer.view);
        json(self.inner.load_generated(frame, Some(glasses), name).map_err(js_err)?)
    }
}
