//! The GPU the renderer runs on. Natively the first adapter wgpu finds (hardware first, then a
//! software one: Mesa's lavapipe); in the browser WebGPU where the browser gives an adapter, else
//! WebGL2 on an offscreen canvas (a WebGL2 adapter exists only for a canvas' context).

use crate::error::{Error, Result};

/// What [`adapter`] found: the adapter, the limits to ask of it, and (WebGL2) the surface whose
/// context the adapter draws with, kept as long as the renderer.
pub(crate) struct Gpu {
    pub(crate) adapter: wgpu::Adapter,
    pub(crate) limits: wgpu::Limits,
    pub(crate) surface: Option<wgpu::Surface<'static>>,
}

fn options<'a, 'w>(surface: Option<&'a wgpu::Surface<'w>>, fallback: bool) -> wgpu::RequestAdapterOptions<'a, 'w> {
    wgpu::RequestAdapterOptions {
        power_preference: if fallback {
            wgpu::PowerPreference::LowPower
        } else {
            wgpu::PowerPreference::HighPerformance
        },
        force_fallback_adapter: fallback,
        compatible_surface: surface,
        apply_limit_buckets: false,
    }
}

/// The native adapter: hardware first, then software.
#[cfg(not(target_arch = "wasm32"))]
pub(crate) async fn adapter() -> Result<Gpu> {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = match instance.request_adapter(&options(None, false)).await {
        Ok(a) => a,
        Err(_) => instance.request_adapter(&options(None, true)).await.map_err(|e| Error::NoAdapter(e.to_string()))?,
    };
    Ok(Gpu { adapter, limits: wgpu::Limits::downlevel_defaults(), surface: None })
}

/// The browser's adapter: WebGPU when it gives one, else WebGL2.
#[cfg(target_arch = "wasm32")]
pub(crate) async fn adapter() -> Result<Gpu> {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = wgpu::Backends::BROWSER_WEBGPU;
    let webgpu = wgpu::util::new_instance_with_webgpu_detection(desc).await;
    // Without `navigator.gpu` the detection leaves the instance no backend: no adapter.
    if let Ok(adapter) = webgpu.request_adapter(&options(None, false)).await {
        return Ok(Gpu { adapter, limits: wgpu::Limits::downlevel_defaults(), surface: None });
    }
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = wgpu::Backends::GL;
    let instance = wgpu::Instance::new(desc);
    let canvas =
        web_sys::OffscreenCanvas::new(1, 1).map_err(|e| Error::NoAdapter(format!("OffscreenCanvas: {e:?}")))?;
    let surface = instance
        .create_surface(wgpu::SurfaceTarget::OffscreenCanvas(canvas))
        .map_err(|e| Error::NoAdapter(format!("no WebGPU adapter, and WebGL2: {e}")))?;
    let adapter = instance
        .request_adapter(&options(Some(&surface), false))
        .await
        .map_err(|e| Error::NoAdapter(format!("no WebGPU adapter, and no WebGL2 one: {e}")))?;
    Ok(Gpu { adapter, limits: wgpu::Limits::downlevel_webgl2_defaults(), surface: Some(surface) })
}

/// A buffer mapping's outcome, as its `map_async` callback sends it.
pub(crate) type Mapped = futures_channel::oneshot::Receiver<std::result::Result<(), wgpu::BufferAsyncError>>;

fn mapped(r: Option<std::result::Result<(), wgpu::BufferAsyncError>>) -> Result<()> {
    r.ok_or_else(|| Error::Gpu("readback: the mapping was dropped".into()))?
        .map_err(|e| Error::Gpu(format!("readback: {e}")))
}

/// Wait until every mapping in `pending` is done: natively the poll blocks until the GPU is.
#[cfg(not(target_arch = "wasm32"))]
pub(crate) async fn wait_for(device: &wgpu::Device, pending: &mut [Mapped]) -> Result<()> {
    device
        .poll(wgpu::PollType::Wait { submission_index: None, timeout: None })
        .map_err(|e| Error::Gpu(format!("poll: {e}")))?;
    for rx in pending {
        mapped(rx.await.ok())?;
    }
    Ok(())
}

/// The browser cannot block: poll, and hand the event loop back (a `setTimeout` of 1 ms) until
/// the mappings are done (WebGL2's fence signals; WebGPU resolves them itself), 60 s at most.
#[cfg(target_arch = "wasm32")]
pub(crate) async fn wait_for(device: &wgpu::Device, pending: &mut [Mapped]) -> Result<()> {
    const MAX_YIELDS: usize = 60_000;
    let mut done = vec![false; pending.len()];
    for _ in 0..MAX_YIELDS {
        device.poll(wgpu::PollType::Poll).map_err(|e| Error::Gpu(format!("poll: {e}")))?;
        for (rx, d) in pending.iter_mut().zip(done.iter_mut()).filter(|(_, d)| !**d) {
            match rx.try_recv() {
                Ok(Some(r)) => {
                    mapped(Some(r))?;
                    *d = true;
                }
                Ok(None) => {}
                Err(_) => mapped(None)?,
            }
        }
        if done.iter().all(|&d| d) {
            return Ok(());
        }
        yield_to_browser().await;
    }
    Err(Error::Gpu(format!("readback: not done after {MAX_YIELDS} turns of the event loop")))
}

/// A promise resolved by `setTimeout(.., 1)`, awaited: the browser runs its GPU work meanwhile.
#[cfg(target_arch = "wasm32")]
async fn yield_to_browser() {
    use wasm_bindgen::JsCast;
    let promise = js_sys::Promise::new(&mut |resolve, _| {
        let global = js_sys::global();
        let timer = js_sys::Reflect::get(&global, &"setTimeout".into())
            .ok()
            .and_then(|f| f.dyn_into::<js_sys::Function>().ok());
        let scheduled = timer.is_some_and(|f| f.call2(&global, &resolve, &wasm_bindgen::JsValue::from(1)).is_ok());
        if !scheduled {
            let _ = resolve.call0(&wasm_bindgen::JsValue::NULL);
        }
    });
    let _ = wasm_bindgen_futures::JsFuture::from(promise).await;
}
