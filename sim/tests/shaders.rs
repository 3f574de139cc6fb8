//! WGSL validation by naga: a broken shader fails here, without a GPU.

#[test]
fn scene_shader_parses_and_validates() {
    let module = match naga::front::wgsl::parse_str(gazepick_sim::render::SCENE_WGSL) {
        Ok(m) => m,
        Err(e) => panic!("scene.wgsl: {}", e.emit_to_string(gazepick_sim::render::SCENE_WGSL)),
    };
    let mut validator =
        naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::default());
    if let Err(e) = validator.validate(&module) {
        panic!("scene.wgsl does not validate: {}", e.emit_to_string(gazepick_sim::render::SCENE_WGSL));
    }
    let entry: Vec<&str> = module.entry_points.iter().map(|e| e.name.as_str()).collect();
    for name in ["vs_main", "fs_main", "fs_ids"] {
        assert!(entry.contains(&name), "entry point {name} missing: {entry:?}");
    }
}

#[test]
fn a_broken_shader_is_caught() {
    let broken = gazepick_sim::render::SCENE_WGSL.replace("return obj.ids.x;", "return obj.ids.q;");
    let parsed = naga::front::wgsl::parse_str(&broken);
    let invalid = match parsed {
        Err(_) => true,
        Ok(m) => naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::default())
            .validate(&m)
            .is_err(),
    };
    assert!(invalid, "a swizzle of a missing component went through");
}
