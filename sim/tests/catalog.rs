//! The catalog and scene specs: the shipped files parse, and bad input names file, line and field.

use gazepick_sim::catalog::Catalog;
use gazepick_sim::spec::{SceneSpec, SensorSpec, DEFAULT_SPEC, OCCLUSION200_SPEC};
use gazepick_sim::Error;

#[test]
fn the_catalog_holds_table1_and_six_more() -> anyhow::Result<()> {
    let cat = Catalog::builtin()?;
    assert_eq!(cat.objects.len(), 18);
    let t1: Vec<_> = cat.objects.iter().filter(|o| o.table1).collect();
    assert_eq!(t1.len(), 12);
    // DESIGN.md's Table 1 sizes, vertical first there, vertical last here.
    for (name, [v, a, b]) in [
        ("cereal1", [0.157, 0.103, 0.037]),
        ("cereal2", [0.155, 0.104, 0.034]),
        ("milk1", [0.128, 0.040, 0.033]),
        ("milk2", [0.130, 0.040, 0.034]),
        ("jam1", [0.057, 0.035, 0.034]),
        ("jam2", [0.058, 0.035, 0.035]),
        ("jam3", [0.069, 0.032, 0.030]),
        ("sugar1", [0.059, 0.056, 0.048]),
        ("sugar2", [0.117, 0.041, 0.036]),
        ("nutella", [0.045, 0.037, 0.037]),
        ("olive-oil", [0.144, 0.023, 0.018]),
        ("tomato-sauce", [0.045, 0.040, 0.038]),
    ] {
        let o = cat.get(name).ok_or_else(|| anyhow::anyhow!("{name} missing"))?;
        assert!(o.table1, "{name}");
        assert_eq!(o.size_m, [a, b, v], "{name}");
    }
    // Look-alike families share the shape exponents and the base colour.
    for fam in [&["cereal1", "cereal2"][..], &["milk1", "milk2"], &["jam1", "jam2", "jam3"]] {
        let first = cat.get(fam[0]).ok_or_else(|| anyhow::anyhow!("missing"))?;
        for n in &fam[1..] {
            let o = cat.get(n).ok_or_else(|| anyhow::anyhow!("missing"))?;
            assert_eq!(o.appearance.base, first.appearance.base, "{n}");
            assert_eq!(o.family, first.family, "{n}");
        }
    }
    SceneSpec::parse(DEFAULT_SPEC, "default.toml")?.pool_indices(&cat, "default.toml")?;
    let occ = SceneSpec::parse(OCCLUSION200_SPEC, "occlusion200.toml")?;
    assert_eq!(occ.count, 200);
    let pool = occ.pool_indices(&cat, "occlusion200.toml")?;
    assert_eq!(pool.len(), 12);
    Ok(())
}

fn err_text<T: std::fmt::Debug>(r: Result<T, Error>) -> String {
    match r {
        Ok(v) => panic!("accepted: {v:?}"),
        Err(e) => e.to_string(),
    }
}

const ONE: &str = r##"
[[object]]
name = "mug"
size_m = [0.04, 0.04, 0.05]
shape = [0.1, 1.0]
mass_kg = 0.3
[object.appearance]
base = "#ffffff"
"##;

#[test]
fn catalog_errors_name_file_line_and_field() {
    assert!(Catalog::parse(ONE, "mine.toml").is_ok());
    // A value out of range: file, the object's line and the field.
    let bad = ONE.replace("size_m = [0.04, 0.04, 0.05]", "size_m = [0.04, -0.04, 0.05]");
    let m = err_text(Catalog::parse(&bad, "mine.toml"));
    assert!(m.starts_with("mine.toml:2:") && m.contains("object.mug.size_m") && m.contains("-0.04"), "{m}");
    // A typo in a key: the parser's line and the key.
    let typo = ONE.replace("mass_kg", "mas_kg");
    let m = err_text(Catalog::parse(&typo, "mine.toml"));
    assert!(m.contains("mine.toml") && m.contains("line 6") && m.contains("mas_kg"), "{m}");
    // A colour that is not #rrggbb.
    let colour = ONE.replace("\"#ffffff\"", "\"white\"");
    let m = err_text(Catalog::parse(&colour, "mine.toml"));
    assert!(m.contains("line 8") && m.contains("white"), "{m}");
    // Non-convex exponents, duplicates, nothing at all.
    let m = err_text(Catalog::parse(&ONE.replace("[0.1, 1.0]", "[0.1, 1.8]"), "mine.toml"));
    assert!(m.contains("object.mug.shape") && m.contains("1.8"), "{m}");
    let m = err_text(Catalog::parse(&format!("{ONE}{ONE}"), "mine.toml"));
    assert!(m.contains("mine.toml:10:") && m.contains("twice"), "{m}");
    let m = err_text(Catalog::parse("", "empty.toml"));
    assert!(m.contains("empty.toml") && m.contains("object"), "{m}");
    // An unknown collider kind.
    let m =
        err_text(Catalog::parse(&ONE.replace("mass_kg = 0.3", "mass_kg = 0.3\ncollider = \"sphere\""), "mine.toml"));
    assert!(m.contains("mine.toml") && m.contains("line 7") && m.contains("sphere"), "{m}");
    // A label window outside [0, 1].
    let win = ONE.replace("base = \"#ffffff\"", "base = \"#ffffff\"\nband = [{ v = [0.5, 1.5], color = \"#000000\" }]");
    let m = err_text(Catalog::parse(&win, "mine.toml"));
    assert!(m.contains("appearance.band[0].v") && m.contains("1.5"), "{m}");
}

#[test]
fn spec_errors_are_clear_and_impossible_specs_fail_up_front() -> anyhow::Result<()> {
    let cat = Catalog::builtin()?;
    let m = err_text(SceneSpec::parse("[objects]\ncount = 4\nvisible_fraction = [0.9, 0.5]\n", "s.toml"));
    assert!(m.starts_with("s.toml:3:") && m.contains("objects.visible_fraction") && m.contains("0.9"), "{m}");
    let m = err_text(SceneSpec::parse("[camera]\ntilt_deg = [10.0, 20.0]\n", "s.toml"));
    assert!(m.contains("s.toml:2:") && m.contains("camera.tilt_deg"), "{m}");
    let m = err_text(SceneSpec::parse("[objects]\nvisible_fraction = [0.5, 1.0]\noccluded_below = 0.4\n", "s.toml"));
    assert!(m.contains("objects.occluded_below") && m.contains("0.4"), "{m}");
    let m = err_text(SceneSpec::parse("[objects]\ncolour = 1\n", "s.toml"));
    assert!(m.contains("s.toml") && m.contains("colour"), "{m}");
    let unknown = SceneSpec::parse("[objects]\npool = [\"cereal1\", \"cereal9\", \"jam1\", \"milk1\"]\n", "s.toml")?;
    let m = err_text(unknown.pool_indices(&cat, "s.toml"));
    assert!(m.contains("s.toml") && m.contains("\"cereal9\"") && m.contains("cereal1"), "{m}");
    let crowded =
        SceneSpec::parse("[objects]\ncount = 30\narea_m = [0.3, 0.3]\n[table]\ndepth_m = [0.5, 0.6]\n", "s.toml")?;
    let m = err_text(crowded.pool_indices(&cat, "s.toml"));
    assert!(m.contains("impossible") && m.contains("pool holds only 18"), "{m}");
    let tight = SceneSpec::parse("[objects]\ncount = 12\npool = [\"table1\"]\narea_m = [0.3, 0.3]\n", "s.toml")?;
    let m = err_text(tight.pool_indices(&cat, "s.toml"));
    assert!(m.contains("impossible") && m.contains("footprint"), "{m}");
    Ok(())
}

/// scenes/default.toml lists the xtion preset's fields as comments: uncommented, they are
/// the preset.
#[test]
fn the_default_spec_comments_are_the_xtion_preset() {
    let fields = toml::Table::try_from(SensorSpec::xtion()).expect("a table");
    let text: String = DEFAULT_SPEC
        .lines()
        .map(|l| match l.strip_prefix("# ") {
            Some(rest) if rest.split(" = ").next().is_some_and(|k| fields.contains_key(k)) => rest,
            _ => l,
        })
        .collect::<Vec<_>>()
        .join("\n");
    let spec = SceneSpec::parse(&text, "default.toml").expect("spec");
    assert_eq!(spec.sensor, SensorSpec::xtion());
    assert!(text.matches("shadow_baseline_m = ").count() == 1, "the comment is there");
}
