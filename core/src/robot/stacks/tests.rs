//! Tests of the stack split: a face with something on it, an overhang, and what is neither.

use super::*;
use crate::base::rng::SplitMix64;
use glam::Vec3;

/// Points on the visible surface of an upright box (its top and the two walls facing -x, -y),
/// standing at height `base`.
fn box_points(rng: &mut SplitMix64, c: DVec2, half: DVec2, base: f64, height: f64, n: usize) -> Vec<DVec3> {
    (0..n)
        .map(|k| {
            let (u, v) = (rng.uniform(-1.0, 1.0), rng.uniform(0.0, 1.0));
            match k % 3 {
                0 => DVec3::new(c.x + u * half.x, c.y + rng.uniform(-1.0, 1.0) * half.y, base + height),
                1 => DVec3::new(c.x - half.x, c.y + u * half.y, base + v * height),
                _ => DVec3::new(c.x + u * half.x, c.y - half.y, base + v * height),
            }
        })
        .collect()
}

#[test]
fn convex_clipping_is_the_intersection() {
    let square = |c: DVec2, r: f64| {
        vec![c + DVec2::new(-r, -r), c + DVec2::new(r, -r), c + DVec2::new(r, r), c + DVec2::new(-r, r)]
    };
    let a = square(DVec2::ZERO, 1.0);
    assert!((polygon_area(&clip_convex(&a, &square(DVec2::new(1.0, 1.0), 1.0))) - 1.0).abs() < 1e-12);
    assert!((polygon_area(&clip_convex(&a, &a)) - 4.0).abs() < 1e-12);
    assert!(polygon_area(&clip_convex(&a, &square(DVec2::new(5.0, 0.0), 1.0))).abs() < 1e-12);
}

#[test]
fn a_jar_on_a_box_splits_at_the_box_top_and_a_box_alone_does_not() {
    let mut rng = SplitMix64::new(1);
    let opts = StackOptions { enabled: true, ..StackOptions::default() };
    let lower = box_points(&mut rng, DVec2::ZERO, DVec2::new(0.05, 0.045), 0.0, 0.12, 3000);
    assert_eq!(support_height(&lower, &opts), None);
    // No rays: only a seen face can split.
    let blind = Sight { sensor: DVec3::new(-1.0, 0.0, 0.5), targets: &[] };
    assert_eq!(split_cluster(&lower, &blind, &opts).len(), 1);
    let upper = box_points(&mut rng, DVec2::new(0.01, 0.0), DVec2::new(0.03, 0.03), 0.12, 0.11, 1500);
    let both: Vec<DVec3> = lower.iter().chain(&upper).copied().collect();
    let h = support_height(&both, &opts).expect("a stack");
    assert!((h - 0.12).abs() < 0.005, "{h}");
    let parts = split_cluster(&both, &blind, &opts);
    assert_eq!(parts.len(), 2);
    assert_eq!(parts[1].below, Some(0));
    // Each part is its own points, but for the upper one's lowest walls (the split is
    // `min_above_m / 2` over the top): under 5 % of its points.
    let n = lower.len();
    let wrong =
        parts[0].members.iter().filter(|&&i| i >= n).count() + parts[1].members.iter().filter(|&&i| i < n).count();
    assert!(wrong * 20 < upper.len(), "{wrong} points in the wrong part");
    // A gable roof of 5 cm on the box (the real carton's top): it narrows from the face up.
    let roof: Vec<DVec3> = (0..2000)
        .map(|k| {
            let t = rng.uniform(0.0, 1.0);
            let side = if k % 2 == 0 { 1.0 } else { -1.0 };
            DVec3::new(side * 0.05 * (1.0 - t), rng.uniform(-0.045, 0.045), 0.12 + 0.05 * t)
        })
        .collect();
    let both: Vec<DVec3> = lower.iter().chain(&roof).copied().collect();
    assert_eq!(support_height(&both, &opts), None, "a roof is not a stack");
    // A dome of 2 cm over a shoulder (a bottle's rounded top) is not something standing on it.
    let dome = box_points(&mut rng, DVec2::ZERO, DVec2::new(0.02, 0.02), 0.12, 0.02, 600);
    let both: Vec<DVec3> = lower.iter().chain(&dome).copied().collect();
    assert_eq!(support_height(&both, &opts), None);
}

/// An upright box: footprint centre, half extents, base and top heights (plane frame).
#[derive(Clone, Copy)]
struct Block {
    c: DVec2,
    half: DVec2,
    z: (f64, f64),
}

/// A depth camera's rays from `sensor` (looking along +x, down) cast on the table (z = 0) and
/// on `blocks`: the first hit of each, and the index of the block it hit (`None`: the table).
fn cast(sensor: DVec3, blocks: &[Block]) -> Vec<(DVec3, Option<usize>)> {
    let mut hits = Vec::new();
    for i in 0..400 {
        for j in 0..400 {
            let d = DVec3::new(1.0, -0.3 + 0.6 * i as f64 / 400.0, -0.7 + 0.65 * j as f64 / 400.0).normalize();
            let mut best = (-sensor.z / d.z, None);
            for (k, b) in blocks.iter().enumerate() {
                let lo = (b.c - b.half).extend(b.z.0);
                let hi = (b.c + b.half).extend(b.z.1);
                let (t0, t1) = (0..3).fold((0.0f64, f64::INFINITY), |(a, z), ax| {
                    let (p, q) = ((lo[ax] - sensor[ax]) / d[ax], (hi[ax] - sensor[ax]) / d[ax]);
                    (a.max(p.min(q)), z.min(p.max(q)))
                });
                if t0 <= t1 && t0 > 0.0 && t0 < best.0 {
                    best = (t0, Some(k));
                }
            }
            if best.0 > 0.0 {
                hits.push((sensor + d * best.0, best.1));
            }
        }
    }
    hits
}

/// Split the cluster of `mine` (the blocks the cluster holds) as the core sees it from `sensor`.
fn overhang_of(
    sensor: DVec3,
    blocks: &[Block],
    mine: &[usize],
    opts: &StackOptions,
) -> (Option<f64>, Vec<Part>, Vec<Option<usize>>) {
    let hits = cast(sensor, blocks);
    let targets: Vec<Vec3> = hits.iter().map(|(p, _)| p.as_vec3()).collect();
    let (points, owner): (Vec<DVec3>, Vec<Option<usize>>) =
        hits.iter().filter(|(_, k)| k.is_some_and(|k| mine.contains(&k))).copied().unzip();
    let sight = Sight { sensor, targets: &targets };
    (overhang_height(&points, &sight, 0.0, opts), split_cluster(&points, &sight, opts), owner)
}

/// Split in two, block 0 below and block 1 above (`owner`: each point's block), with under 5 %
/// of the points in the wrong part.
fn assert_parts_are_blocks(parts: &[Part], owner: &[Option<usize>]) {
    assert_eq!(parts.len(), 2, "split in two");
    let wrong = parts[0].members.iter().filter(|&&i| owner[i] == Some(1)).count()
        + parts[1].members.iter().filter(|&&i| owner[i] == Some(0)).count();
    assert!(wrong * 20 < owner.len(), "{wrong} of {} points in the wrong part", owner.len());
}

/// `upper` standing on `carton` (the blocks 0 and 1), seen from [`SENSOR`]: split at the
/// carton's top (within a slice), each part its block's points, the upper one on the lower.
fn assert_splits_at_the_carton_top(carton: Block, upper: Block, what: &str) {
    let opts = StackOptions { enabled: true, ..StackOptions::default() };
    let (h, parts, owner) = overhang_of(SENSOR, &[carton, upper], &[0, 1], &opts);
    let h = h.unwrap_or_else(|| panic!("{what}: not split"));
    assert!((h - carton.z.1).abs() < 0.012, "{what}: support at {h}");
    assert_parts_are_blocks(&parts, &owner);
    assert!((parts[1].base_m - h).abs() < 1e-12 && parts[1].below == Some(0), "{what}: {:?}", parts[1]);
}

/// The sensor of the ray-cast tests (plane frame): 0.9 m before the blocks, 0.55 m up.
const SENSOR: DVec3 = DVec3::new(-0.9, 0.0, 0.55);

/// A box wider than the carton it stands on hides the carton's top: no face to split at, but
/// the slices widen at the box's foot and the rays pass under its overhang. One box as tall
/// as both, its lower side hidden by a shorter one in front, widens as much at the hidden
/// part's top, but nothing is seen under it: not split.
#[test]
fn a_box_on_a_narrower_carton_splits_at_its_foot_and_a_box_hidden_below_does_not() {
    let (sensor, opts) = (SENSOR, StackOptions { enabled: true, ..StackOptions::default() });
    let carton = Block { c: DVec2::ZERO, half: DVec2::new(0.033, 0.04), z: (0.0, 0.256) };
    let sugar = Block { c: DVec2::new(0.004, 0.0), half: DVec2::new(0.048, 0.056), z: (0.256, 0.374) };
    assert_splits_at_the_carton_top(carton, sugar, "a wider box");

    let tall = Block { c: DVec2::ZERO, half: DVec2::new(0.048, 0.056), z: (0.0, 0.374) };
    let front = Block { c: DVec2::new(-0.15, -0.045), half: DVec2::new(0.03, 0.03), z: (0.0, 0.2) };
    let (h, parts, _) = overhang_of(sensor, &[tall, front], &[0], &opts);
    assert_eq!(h, None, "a hidden lower side is not an overhang");
    assert_eq!(parts.len(), 1);
    // It is the free space that tells them apart: without it the hidden side is a step.
    let blind = StackOptions { free_share: 0.0, ..opts };
    assert!(overhang_of(sensor, &[tall, front], &[0], &blind).0.is_some(), "the hidden side widens the slices");
}

/// A jar on a wider carton, seen from low down: the carton's top shows as thin strips beside
/// the jar, but the cluster's slices narrow at once on both sides and go on up between upright
/// walls, which no convex object does. Two boxes of different heights side by side narrow on
/// one side only (the taller one's outer wall goes on down): not split.
#[test]
fn a_jar_on_a_wider_carton_splits_where_the_slices_narrow_and_two_boxes_side_by_side_do_not() {
    let (sensor, opts) = (SENSOR, StackOptions { enabled: true, ..StackOptions::default() });
    let carton = Block { c: DVec2::ZERO, half: DVec2::new(0.033, 0.05), z: (0.0, 0.256) };
    let jar = Block { c: DVec2::new(-0.005, 0.004), half: DVec2::new(0.026, 0.03), z: (0.256, 0.37) };
    assert_splits_at_the_carton_top(carton, jar, "a narrower jar");

    let tall = Block { c: DVec2::new(0.0, -0.03), half: DVec2::new(0.03, 0.03), z: (0.0, 0.3) };
    let short = Block { c: DVec2::new(0.0, 0.03), half: DVec2::new(0.03, 0.03), z: (0.0, 0.15) };
    let (h, _, _) = overhang_of(sensor, &[tall, short], &[0, 1], &opts);
    assert_eq!(h, None, "side by side is not a stack");
    // Narrowing on one side is what side by side does: allowed, it would split.
    let one_side = StackOptions { inward_side_m: -1.0, ..opts };
    assert!(overhang_of(sensor, &[tall, short], &[0, 1], &one_side).0.is_some());
}

/// A tin as wide as its carton but jutting out over the carton's front hides the carton's top;
/// the rays under the tin's front end on the carton's face behind: split. The same front with
/// the lower part hidden by a box in front: nothing is seen under it, not split.
#[test]
fn a_tin_jutting_over_its_cartons_front_splits_and_a_front_hidden_below_does_not() {
    let (sensor, opts) = (SENSOR, StackOptions { enabled: true, ..StackOptions::default() });
    let carton = Block { c: DVec2::ZERO, half: DVec2::new(0.033, 0.04), z: (0.0, 0.256) };
    let tin = Block { c: DVec2::new(-0.02, 0.0), half: DVec2::new(0.04, 0.04), z: (0.256, 0.346) };
    assert_splits_at_the_carton_top(carton, tin, "a tin jutting out");

    // One box, the tin's front all the way down, its lower front hidden by a box in front: the
    // lower slices' nearest points are on its side wall, further back.
    let tall = Block { c: DVec2::new(-0.02, 0.1), half: DVec2::new(0.04, 0.04), z: (0.0, 0.346) };
    let front = Block { c: DVec2::new(-0.15, 0.1), half: DVec2::new(0.03, 0.06), z: (0.0, 0.2) };
    let (h, _, _) = overhang_of(sensor, &[tall, front], &[0], &opts);
    assert_eq!(h, None, "a hidden lower front is not an overhang");
    let blind = StackOptions { free_share: 0.0, ..opts };
    assert!(overhang_of(sensor, &[tall, front], &[0], &blind).0.is_some(), "the hidden front is a step");
}
