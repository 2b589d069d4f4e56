//! The lines of a synthetic scene as matched image segments ([`LineTracks`]), and noise-free
//! scenes of generic projective cameras and 3D lines ([`projective_lines`]).

use super::build::project;
use super::sample::{in_cube, stream, symmetric, uniform, Stage};
use super::scene::Scene;
use crate::geom::{hom, Mat34, Vec3, Vec4};
use crate::io::LineTracks;
use rand::RngExt;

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

/// A noise-free scene of generic projective cameras, points and 3D lines, with the lines'
/// images at arbitrary scales ([`projective_lines`]): the input of exactness checks of the
/// via-point transfers and of the via-point matrix (Triggs, CVPR'96, §3), which must hold for
/// any projective cameras and any scales of the homogeneous image lines and via-points.
#[derive(Debug, Clone, PartialEq)]
pub struct ProjectiveLines {
    /// Cameras `P_i`, every entry uniform in `[−1, 1]`: centres anywhere, points on either
    /// side, so projective depths of both signs occur.
    pub cameras: Vec<Mat34>,
    /// Points `X_p`, uniform in the cube `[−1, 1]³` (homogeneous, last coordinate 1).
    pub points: Vec<Vec4>,
    /// Two points `Y_l`, `Z_l` of each 3D line, uniform in the cube (last coordinate 1): the
    /// true via-points.
    pub via: Vec<[Vec4; 2]>,
    /// `line_scales[i][l]`: the signed scale of the image of line `l` in view `i`, magnitude
    /// uniform in `[0.5, 2]`, sign random.
    pub line_scales: Vec<Vec<f64>>,
    /// `lines[i][l] = line_scales[i][l] · u / ‖u‖` with `u = (P_i Y_l) × (P_i Z_l)`: the exact
    /// image lines at their arbitrary scales.
    pub lines: Vec<Vec<Vec3>>,
    /// `via_scales[l] = [s, t]`: the given via-points of line `l` are `P Y_l / s` and
    /// `P Z_l / t` ([`ProjectiveLines::via_image`]), with `s` uniform in `[0.5, 2]` and `t` in
    /// `[−2, −0.5]` (one of each sign).
    pub via_scales: Vec<[f64; 2]>,
    /// Per view, an arbitrary factor `10^u`, `u` uniform in `[−2, 2]`: the kind of common
    /// factor a view's rows of a measurement matrix carry from estimated tensor scales.
    pub view_scales: Vec<f64>,
}

/// `views` cameras, `points` points and `lines` 3D lines of a [`ProjectiveLines`] scene for
/// `seed`.
///
/// Random draws: the cameras (row by row) and then the points from the geometry stream; the
/// view scales, then per line its two points, its image scales (magnitude, sign, view by view)
/// and its via-point scales from the lines stream. A line through a camera centre, whose image
/// is undefined, has probability zero.
pub fn projective_lines(views: usize, lines: usize, points: usize, seed: u64) -> ProjectiveLines {
    let mut rng = stream(seed, Stage::Geometry);
    let cameras = (0..views)
        .map(|_| Mat34::from_fn(|_, _| symmetric(&mut rng, 1.0)))
        .collect();
    let points = (0..points)
        .map(|_| in_cube(&mut rng, 1.0).push(1.0))
        .collect();
    let mut rng = stream(seed, Stage::Lines);
    let view_scales = (0..views)
        .map(|_| 10f64.powf(symmetric(&mut rng, 2.0)))
        .collect();
    let mut scene = ProjectiveLines {
        cameras,
        points,
        via: Vec::with_capacity(lines),
        line_scales: vec![Vec::with_capacity(lines); views],
        lines: vec![Vec::with_capacity(lines); views],
        via_scales: Vec::with_capacity(lines),
        view_scales,
    };
    for l in 0..lines {
        scene.via.push([
            in_cube(&mut rng, 1.0).push(1.0),
            in_cube(&mut rng, 1.0).push(1.0),
        ]);
        for i in 0..views {
            let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
            scene.line_scales[i].push(sign * uniform(&mut rng, 0.5, 2.0));
            scene.lines[i].push(Vec3::zeros());
        }
        scene
            .via_scales
            .push([uniform(&mut rng, 0.5, 2.0), uniform(&mut rng, -2.0, -0.5)]);
        scene.set_line(l, scene.via[l]);
    }
    scene
}

impl ProjectiveLines {
    /// Replace line `l` by the line through the two points `via` (its via-points), keeping
    /// its scales: for instance a line placed in an epipolar plane.
    pub fn set_line(&mut self, l: usize, via: [Vec4; 2]) {
        self.via[l] = via;
        for (i, p) in self.cameras.iter().enumerate() {
            let u = (p * via[0]).cross(&(p * via[1]));
            self.lines[i][l] = u / u.norm() * self.line_scales[i][l];
        }
    }

    /// Via-point `c` (0 or 1) of line `l` in view `i` at its given scale:
    /// `P_i Y_l / s` or `P_i Z_l / t` with `[s, t] = via_scales[l]`.
    pub fn via_image(&self, i: usize, l: usize, c: usize) -> Vec3 {
        self.cameras[i] * self.via[l][c] / self.via_scales[l][c]
    }

    /// The via-points of every line in view `root` at their given scales
    /// ([`via_image`](Self::via_image)): the root of a transfer.
    pub fn root_via(&self, root: usize) -> Vec<[Vec3; 2]> {
        (0..self.via.len())
            .map(|l| [self.via_image(root, l, 0), self.via_image(root, l, 1)])
            .collect()
    }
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
