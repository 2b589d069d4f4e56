//! The lines of a synthetic scene as matched image segments ([`LineTracks`]).

use super::build::project;
use super::scene::Scene;
use crate::geom::hom;
use crate::io::LineTracks;

/// The measured lines of `scene` (protocol C) as segments: in view `i`, line `l` is the
/// segment of the measured line `scene.line_images[i][l]` between the feet of the
/// perpendiculars from the two *noise-free* projected endpoints.
///
/// The scene stores the measured (noisy) image lines, not the noisy endpoints they were drawn
/// through, so the segment takes its position along the line from the true endpoints and all
/// of its noise from the measured line: the segment lies exactly on the measured line and
/// spans the true segment's extent. Entries whose measured line is `None` (coinciding noisy
/// endpoints) are missing. A scene without lines gives 0 line tracks.
pub fn line_tracks(scene: &Scene) -> LineTracks {
    let mut out = LineTracks::new(scene.views(), scene.lines.len());
    for (i, cam) in scene.cameras.iter().enumerate() {
        for (l, (a, b)) in scene.lines.iter().enumerate() {
            let Some(line) = scene
                .line_images
                .get(i)
                .and_then(|v| v.get(l))
                .copied()
                .flatten()
            else {
                continue;
            };
            // line is scaled so that a² + b² = 1: l · (u, v, 1) is the signed distance.
            let foot = |x| {
                let p = project(cam, x);
                p - line.xy() * line.dot(&hom(&p))
            };
            out.set(i, l, [foot(a), foot(b)]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{arc, ArcParams, SynthOptions};

    #[test]
    fn segments_lie_on_the_measured_lines_near_the_true_endpoints() {
        let s = arc(&ArcParams::default(), &SynthOptions::seeded(5)).unwrap();
        let t = line_tracks(&s);
        assert_eq!((t.views(), t.lines()), (10, 50));
        for i in 0..10 {
            for l in 0..50 {
                let measured = s.line_images[i][l].unwrap();
                let seg = t.segment(i, l).unwrap();
                for (p, x) in seg.iter().zip([&s.lines[l].0, &s.lines[l].1]) {
                    assert!(measured.dot(&hom(p)).abs() < 1e-9);
                    // ±1 px endpoint noise moves the line by at most a few px at the ends.
                    assert!((p - project(&s.cameras[i], x)).norm() < 3.0);
                }
                let l2 = t.line(i, l).unwrap();
                assert!(l2.cross(&measured).norm() < 1e-9);
            }
        }
    }
}
