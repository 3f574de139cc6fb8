// gazepick scene shader: lit, textured objects and table; linear depth, incidence and instance id.
//
// Frames: positions arrive in the object frame, `base_from_object` takes them to the robot `base`
// frame, `clip_from_base` (pinhole intrinsics + optical_from_base) to clip space. Depth out is
// metres along the optical axis, not the z buffer.

struct Camera {
    clip_from_base: mat4x4<f32>,
    eye: vec4<f32>,
    forward: vec4<f32>,
    // xyz: unit vector towards the light (base); w: directional intensity.
    light: vec4<f32>,
    // x: ambient; y: table texture (0 wood, 1 cloth, 2 plain).
    params: vec4<f32>,
    table_color: vec4<f32>,
};

struct Object {
    base_from_object: mat4x4<f32>,
    // xyz: semi-axes (m); w: gloss.
    size: vec4<f32>,
    lid: vec4<f32>,
    bottom: vec4<f32>,
    // Flat colour of floor and walls.
    color: vec4<f32>,
    // x: instance id; y: material (0 label, 1 table, 2 floor, 3 wall); z: texture layer.
    ids: vec4<u32>,
};

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var labels: texture_2d_array<f32>;
@group(0) @binding(2) var label_sampler: sampler;
@group(1) @binding(0) var<uniform> obj: Object;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) local: vec3<f32>,
    @location(1) normal_local: vec3<f32>,
    @location(2) world: vec3<f32>,
    @location(3) normal_world: vec3<f32>,
    @location(4) depth_m: f32,
};

@vertex
fn vs_main(@location(0) position: vec3<f32>, @location(1) normal: vec3<f32>) -> VsOut {
    var out: VsOut;
    let world = obj.base_from_object * vec4<f32>(position, 1.0);
    out.clip = cam.clip_from_base * world;
    out.local = position;
    out.normal_local = normal;
    out.world = world.xyz;
    out.normal_world = (obj.base_from_object * vec4<f32>(normal, 0.0)).xyz;
    out.depth_m = dot(world.xyz - cam.eye.xyz, cam.forward.xyz);
    return out;
}

struct FsOut {
    @location(0) color: vec4<f32>,
    // x: depth along the optical axis (m); y: |cos| of the incidence angle. The f32 bits in an
    // integer target: renderable on every back end (WebGL2 needs no EXT_color_buffer_float), and
    // read back as the same f32s.
    @location(1) geometry: vec2<u32>,
    @location(2) id: u32,
};

const PI: f32 = 3.14159265;

fn label_albedo(p: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    let nl = normalize(n);
    if (nl.z > 0.75) {
        return obj.lid.rgb;
    }
    if (nl.z < -0.75) {
        return obj.bottom.rgb;
    }
    let omega = atan2(p.y / obj.size.y, p.x / obj.size.x);
    var u: f32;
    if (omega >= 0.0) {
        u = 0.5 * (omega / PI);
    } else {
        u = 0.5 + 0.5 * ((omega + PI) / PI);
    }
    let v = clamp(0.5 + 0.5 * p.z / obj.size.z, 0.0, 1.0);
    return textureSampleLevel(labels, label_sampler, vec2<f32>(u, 1.0 - v), i32(obj.ids.z), 0.0).rgb;
}

fn table_albedo(w: vec3<f32>) -> vec3<f32> {
    let base = cam.table_color.rgb;
    let kind = cam.params.y;
    if (kind < 0.5) {
        // Wood: planks 12 cm wide along y, grain along the planks with slow waviness.
        let plank = floor(w.x / 0.12);
        let shade = 0.94 + 0.06 * fract(sin(plank * 12.9898) * 43758.5453);
        let g = sin(w.x * 90.0 + 2.0 * sin(w.y * 7.0 + plank) + 1.2 * sin(w.y * 19.0 + w.x * 3.0));
        let fine = sin(w.x * 520.0 + w.y * 5.0 + plank * 3.0);
        let seam = step(0.985, fract(w.x / 0.12));
        return base * shade * (0.93 + 0.04 * g + 0.02 * fine) * (1.0 - 0.35 * seam);
    }
    if (kind < 1.5) {
        // Checked cloth, 4 cm squares.
        let c = (i32(floor(w.x / 0.04)) + i32(floor(w.y / 0.04))) & 1;
        let stripe = step(0.9, fract(w.x / 0.04)) + step(0.9, fract(w.y / 0.04));
        if (c == 0) {
            return base;
        }
        return mix(vec3<f32>(0.93, 0.93, 0.9), base, 0.25 * min(stripe, 1.0));
    }
    return base * (0.97 + 0.03 * sin(w.x * 37.0) * sin(w.y * 41.0));
}

@fragment
fn fs_main(in: VsOut) -> FsOut {
    var out: FsOut;
    let material = obj.ids.y;
    var albedo: vec3<f32>;
    if (material == 0u) {
        albedo = label_albedo(in.local, in.normal_local);
    } else if (material == 1u) {
        albedo = table_albedo(in.world);
    } else {
        albedo = obj.color.rgb;
    }
    let n = normalize(in.normal_world);
    let to_eye = normalize(cam.eye.xyz - in.world);
    let l = cam.light.xyz;
    let diffuse = max(dot(n, l), 0.0);
    let h = normalize(l + to_eye);
    let spec = pow(max(dot(n, h), 0.0), 40.0) * obj.size.w * step(0.0, dot(n, l));
    let lit = albedo * (cam.params.x + cam.light.w * diffuse) + vec3<f32>(spec * cam.light.w);
    out.color = vec4<f32>(clamp(lit, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0);
    out.geometry = bitcast<vec2<u32>>(vec2<f32>(in.depth_m, abs(dot(n, to_eye))));
    out.id = obj.ids.x;
    return out;
}

// Id-only pass for visibility checks: no shading, one target.
@fragment
fn fs_ids(in: VsOut) -> @location(0) u32 {
    return obj.ids.x;
}
