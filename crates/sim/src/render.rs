//! A software renderer (euc rasteriser, flat shading, depth test) that draws
//! the scene from a calibrated pinhole camera. Robot keypoints carry unlit
//! markers of distinct saturated colours so a detector can find them, as a
//! fine-tuned pose model would on a real robot.

use euc::{buffer::Buffer2d, rasterizer, Pipeline};
use glam::{DMat4, DVec3};
use pa_core::embodiment::KeypointSite;
use pa_core::kinematics::origin;
use pa_core::{Embodiment, Image, PinholeCamera};

use crate::scene::{
    Button, SceneState, Shape, BUTTON_CAP_HEIGHT_M, BUTTON_CAP_RADIUS_M, BUTTON_HOUSING_HEIGHT_M,
    BUTTON_HOUSING_RADIUS_M, STAIN_CELL_M, TABLE_X_RANGE_M, TABLE_Y_RANGE_M,
};
use crate::world::{finger_pose, PALM_DEPTH_M};

/// Radius of a joint marker, metres (larger than the links, like a joint housing).
pub const JOINT_MARKER_RADIUS_M: f64 = 0.03;
/// Radius of the fingertip marker, metres.
pub const FINGERTIP_MARKER_RADIUS_M: f64 = 0.016;
/// Background colour.
pub const BACKGROUND: [u8; 3] = [38, 42, 50];

pub use pa_adapter::detector::{marker_color, MARKER_MIN_PIXELS};

/// What to draw.
#[derive(Clone, Copy, Debug)]
pub struct RenderOptions {
    /// Draw the keypoint markers.
    pub markers: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self { markers: true }
    }
}

/// Triangles in world coordinates with one colour each.
#[derive(Default)]
struct Mesh {
    triangles: Vec<([DVec3; 3], [u8; 3], bool)>,
}

impl Mesh {
    fn tri(&mut self, a: DVec3, b: DVec3, c: DVec3, color: [u8; 3], unlit: bool) {
        self.triangles.push(([a, b, c], color, unlit));
    }

    fn quad(&mut self, a: DVec3, b: DVec3, c: DVec3, d: DVec3, color: [u8; 3]) {
        self.tri(a, b, c, color, false);
        self.tri(a, c, d, color, false);
    }

    fn cuboid(&mut self, pose: &DMat4, h: [f64; 3], color: [u8; 3]) {
        let corner = |sx: f64, sy: f64, sz: f64| {
            pose.transform_point3(DVec3::new(sx * h[0], sy * h[1], sz * h[2]))
        };
        let faces: [[(f64, f64, f64); 4]; 6] = [
            [(1., -1., -1.), (1., 1., -1.), (1., 1., 1.), (1., -1., 1.)],
            [
                (-1., -1., -1.),
                (-1., -1., 1.),
                (-1., 1., 1.),
                (-1., 1., -1.),
            ],
            [(-1., 1., -1.), (-1., 1., 1.), (1., 1., 1.), (1., 1., -1.)],
            [
                (-1., -1., -1.),
                (1., -1., -1.),
                (1., -1., 1.),
                (-1., -1., 1.),
            ],
            [(-1., -1., 1.), (1., -1., 1.), (1., 1., 1.), (-1., 1., 1.)],
            [
                (-1., -1., -1.),
                (-1., 1., -1.),
                (1., 1., -1.),
                (1., -1., -1.),
            ],
        ];
        for f in faces {
            let [a, b, c, d] = f.map(|(x, y, z)| corner(x, y, z));
            self.quad(a, b, c, d, color);
        }
    }

    fn shape(&mut self, pose: &DMat4, shape: &Shape, color: [u8; 3]) {
        match *shape {
            Shape::Cuboid { half_extents_m } => self.cuboid(pose, half_extents_m, color),
            Shape::Ball { radius_m } => self.sphere(origin(pose), radius_m, color, false),
            Shape::Cylinder {
                radius_m,
                half_height_m,
            } => {
                let axis = pose.z_axis.truncate() * half_height_m;
                let c = origin(pose);
                self.cylinder(c - axis, c + axis, radius_m, color);
            }
        }
    }

    fn cylinder(&mut self, a: DVec3, b: DVec3, radius: f64, color: [u8; 3]) {
        let axis = b - a;
        if axis.length() < 1e-9 {
            return;
        }
        let dir = axis.normalize();
        let u = dir.any_orthonormal_vector();
        let v = dir.cross(u);
        let sides = 10;
        let ring = |i: usize| {
            let t = i as f64 / sides as f64 * std::f64::consts::TAU;
            (u * t.cos() + v * t.sin()) * radius
        };
        for i in 0..sides {
            let (r0, r1) = (ring(i), ring(i + 1));
            self.quad(a + r0, a + r1, b + r1, b + r0, color);
            self.tri(a, a + r1, a + r0, color, false);
            self.tri(b, b + r0, b + r1, color, false);
        }
    }

    fn sphere(&mut self, c: DVec3, radius: f64, color: [u8; 3], unlit: bool) {
        let (rings, segments) = (7, 12);
        let point = |i: usize, j: usize| {
            let theta = i as f64 / rings as f64 * std::f64::consts::PI;
            let phi = j as f64 / segments as f64 * std::f64::consts::TAU;
            c + DVec3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            ) * radius
        };
        for i in 0..rings {
            for j in 0..segments {
                let (p00, p01, p10, p11) = (
                    point(i, j),
                    point(i, j + 1),
                    point(i + 1, j),
                    point(i + 1, j + 1),
                );
                self.tri(p00, p10, p11, color, unlit);
                self.tri(p00, p11, p01, color, unlit);
            }
        }
    }
}

impl Mesh {
    /// A marker as a disc facing the camera, pushed toward it by its radius:
    /// the disc lies on the ray through the keypoint, so its centre projects
    /// exactly where the keypoint does, and the links meeting at the joint
    /// never hide it (only what is really in front does).
    fn marker_disc(&mut self, centre: DVec3, radius: f64, eye: DVec3, color: [u8; 3]) {
        let to_eye = (eye - centre).normalize();
        let c = centre + to_eye * radius;
        let u = to_eye.any_orthonormal_vector();
        let v = to_eye.cross(u);
        let segments = 16;
        let rim = |i: usize| {
            let t = i as f64 / segments as f64 * std::f64::consts::TAU;
            c + (u * t.cos() + v * t.sin()) * radius
        };
        for i in 0..segments {
            self.tri(c, rim(i), rim(i + 1), color, true);
        }
    }
}

fn shade(tri: &[DVec3; 3], color: [u8; 3], unlit: bool, eye: DVec3) -> (f32, f32, f32) {
    let c = color.map(|v| v as f32 / 255.0);
    if unlit {
        return (c[0], c[1], c[2]);
    }
    let mut n = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize_or_zero();
    // Two-sided: face the normal toward the camera.
    if n.dot(eye - tri[0]) < 0.0 {
        n = -n;
    }
    let light = DVec3::new(0.45, 0.25, 1.0).normalize();
    let k = (0.45 + 0.5 * n.dot(light).max(0.0)) as f32;
    (c[0] * k, c[1] * k, c[2] * k)
}

struct Flat;

impl Pipeline for Flat {
    type Vertex = ([f32; 4], (f32, f32, f32));
    type VsOut = (f32, f32, f32);
    type Pixel = u32;

    fn vert(&self, v: &Self::Vertex) -> ([f32; 4], Self::VsOut) {
        (v.0, v.1)
    }

    fn frag(&self, c: &Self::VsOut) -> Self::Pixel {
        let q = |x: f32| round_non_negative(x.clamp(0.0, 1.0) * 255.0);
        (q(c.0) << 16) | (q(c.1) << 8) | q(c.2)
    }
}

/// `x.round()` for `x` in [0, 2^23), exactly, without the libm call that
/// `f32::round` is on x86-64 (a tenth of all rendering time): the
/// difference from the truncation is exact there, so comparing it with
/// one half rounds halves away from zero as `round` does.
fn round_non_negative(x: f32) -> u32 {
    let whole = x as u32;
    whole + u32::from(x - whole as f32 >= 0.5)
}

/// Colours of the scene's surfaces.
mod palette {
    pub const TABLE: [u8; 3] = [150, 118, 86];
    pub const ZONE: [u8; 3] = [84, 150, 96];
    /// The second zone (the rope tail's), blue so the two are told apart.
    pub const SECOND_ZONE: [u8; 3] = [80, 110, 170];
    pub const LIQUID: [u8; 3] = [70, 60, 120];
    pub const LINK: [u8; 3] = [168, 172, 182];
    pub const BASE: [u8; 3] = [90, 96, 110];
    pub const GRIPPER: [u8; 3] = [70, 74, 84];
}

/// The scene in four layers, drawn in this order.
struct Layers {
    /// Table, zones, buttons and the stain: what the frames of a video
    /// mostly share, so their drawing is kept ([`FixturesCache`]).
    fixtures: Mesh,
    /// The objects.
    objects: Mesh,
    /// Links, pedestals and grippers.
    robot: Mesh,
    /// Keypoint markers.
    markers: Mesh,
}

fn scene_layers(e: &Embodiment, scene: &SceneState, options: RenderOptions, eye: DVec3) -> Layers {
    let mut m = Mesh::default();
    let (x0, x1) = TABLE_X_RANGE_M;
    let (y0, y1) = TABLE_Y_RANGE_M;
    m.cuboid(
        &DMat4::from_translation(DVec3::new((x0 + x1) / 2.0, (y0 + y1) / 2.0, -0.02)),
        [(x1 - x0) / 2.0, (y1 - y0) / 2.0, 0.02],
        palette::TABLE,
    );
    for (zone, colour) in [
        (scene.zone, palette::ZONE),
        (scene.second_zone, palette::SECOND_ZONE),
    ] {
        if let Some(z) = zone {
            let (c, h) = (z.centre_m, z.half_extents_m);
            let p = |sx: f64, sy: f64| DVec3::new(c.x + sx * h.x, c.y + sy * h.y, 0.001);
            m.quad(p(-1., -1.), p(1., -1.), p(1., 1.), p(-1., 1.), colour);
        }
    }
    for b in &scene.buttons {
        let c = b.centre_m;
        m.cylinder(
            c.extend(0.0),
            c.extend(BUTTON_HOUSING_HEIGHT_M),
            BUTTON_HOUSING_RADIUS_M,
            palette::BASE,
        );
        let top = Button::rest_top_m() - b.travel_m;
        m.cylinder(
            c.extend(top - BUTTON_CAP_HEIGHT_M),
            c.extend(top),
            BUTTON_CAP_RADIUS_M,
            b.colour,
        );
    }
    for cell in scene.stain.iter().filter(|c| !c.wiped) {
        let h = STAIN_CELL_M / 2.0;
        let p = |sx: f64, sy: f64| cell.centre_m.extend(0.0015) + DVec3::new(sx * h, sy * h, 0.0);
        m.quad(
            p(-1., -1.),
            p(1., -1.),
            p(1., 1.),
            p(-1., 1.),
            palette::LIQUID,
        );
    }
    let fixtures = std::mem::take(&mut m);
    for o in &scene.objects {
        let pose = o.pose();
        m.shape(&pose, &o.shape, o.color);
        for part in &o.parts {
            m.shape(&(pose * part.pose()), &part.shape, o.color);
        }
    }
    let objects = std::mem::take(&mut m);
    let q = &scene.joints;
    let torso = e.torso_frames(q);
    if let (Some(t), Some(first)) = (&e.torso, torso.first()) {
        // The pedestal up to the torso's base, then the torso's links.
        let base = origin(first);
        m.cylinder(DVec3::new(base.x, base.y, 0.0), base, 0.05, palette::BASE);
        for w in torso.windows(2) {
            m.cylinder(origin(&w[0]), origin(&w[1]), t.link_radius_m, palette::LINK);
        }
    }
    for (a, arm) in e.arms.iter().enumerate() {
        let frames = e.arm_frames(a, q);
        let base = origin(&frames[0]);
        if e.torso.is_none() {
            // The pedestal from the table top up to the arm's base.
            m.cylinder(DVec3::new(base.x, base.y, 0.0), base, 0.05, palette::BASE);
        }
        for w in frames.windows(2) {
            m.cylinder(
                origin(&w[0]),
                origin(&w[1]),
                arm.link_radius_m,
                palette::LINK,
            );
        }
        // `frames` ends with the tip frame (it is never empty).
        let flange = frames.last().copied().unwrap_or_default();
        let g = &arm.gripper;
        let half_span = g.max_opening_m / 2.0 + g.finger_thickness_m;
        m.cuboid(
            &(flange * DMat4::from_translation(DVec3::new(0.0, 0.0, PALM_DEPTH_M / 2.0))),
            [0.02, half_span, PALM_DEPTH_M / 2.0],
            palette::GRIPPER,
        );
        let opening = e.gripper_opening(a, q);
        let half_len = (g.finger_length_m - PALM_DEPTH_M) / 2.0;
        for side in 0..2 {
            m.cuboid(
                &finger_pose(&flange, g, opening, side),
                [g.finger_width_m / 2.0, g.finger_thickness_m / 2.0, half_len],
                palette::GRIPPER,
            );
        }
    }
    let robot = std::mem::take(&mut m);
    if options.markers {
        let n = e.keypoints.len();
        for (k, (kp, p)) in e.keypoints.iter().zip(e.keypoints_world(q)).enumerate() {
            let r = match kp.site {
                KeypointSite::Frame(_) => JOINT_MARKER_RADIUS_M,
                KeypointSite::Fingertip | KeypointSite::SecondFingertip => {
                    FINGERTIP_MARKER_RADIUS_M
                }
            };
            m.marker_disc(p, r, eye, marker_color(k, n));
        }
    }
    Layers {
        fixtures,
        objects,
        robot,
        markers: m,
    }
}

/// Draws the scene as the camera sees it.
pub fn render(
    e: &Embodiment,
    scene: &SceneState,
    camera: &PinholeCamera,
    options: RenderOptions,
) -> Image {
    let color = rasterise(e, scene, camera, options, true);
    let rgb = color
        .as_ref()
        .iter()
        .flat_map(|p| [(p >> 16) as u8, (p >> 8) as u8, *p as u8])
        .collect();
    Image {
        width: camera.width_px,
        height: camera.height_px,
        rgb,
    }
}

/// Which keypoints the camera sees: their markers show at least
/// [`MARKER_MIN_PIXELS`] pixels (the marker detector's own minimum), hidden
/// neither by the table nor by an object (as in [`render`], the robot's own
/// links hide no marker). A keypoint out of view is not seen. Whether or not
/// the frame shows the markers, this is what an exported label calls visible.
pub fn keypoints_seen(e: &Embodiment, scene: &SceneState, camera: &PinholeCamera) -> Vec<bool> {
    let color = rasterise(e, scene, camera, RenderOptions { markers: true }, false);
    let n = e.keypoints.len();
    let packed: Vec<u32> = (0..n)
        .map(|k| {
            let c = marker_color(k, n);
            ((c[0] as u32) << 16) | ((c[1] as u32) << 8) | c[2] as u32
        })
        .collect();
    let mut pixels = vec![0u32; n];
    for p in color.as_ref() {
        if let Some(k) = packed.iter().position(|c| c == p) {
            pixels[k] += 1;
        }
    }
    pixels.into_iter().map(|c| c >= MARKER_MIN_PIXELS).collect()
}

/// The colour buffer of the scene (`0xRRGGBB` per pixel), the robot's
/// links drawn or not.
fn rasterise(
    e: &Embodiment,
    scene: &SceneState,
    camera: &PinholeCamera,
    options: RenderOptions,
    draw_robot: bool,
) -> Buffer2d<u32> {
    let eye = origin(&camera.world_from_camera);
    let layers = scene_layers(e, scene, options, eye);
    let (w, h) = (camera.width_px as usize, camera.height_px as usize);
    let camera_from_world = camera.world_from_camera.inverse();
    let clip = |p: DVec3| -> Option<[f32; 4]> {
        let c = camera_from_world.transform_point3(p);
        if c.z < 0.05 {
            return None;
        }
        let x = (2.0 * camera.fx_px * c.x + (2.0 * camera.cx_px - w as f64) * c.z) / w as f64;
        let y = ((h as f64 - 2.0 * camera.cy_px) * c.z - 2.0 * camera.fy_px * c.y) / h as f64;
        Some([x as f32, y as f32, (c.z * c.z / 100.0) as f32, c.z as f32])
    };
    let vertices = |mesh: &Mesh| -> Vec<Vertex> {
        let mut out = Vec::with_capacity(mesh.triangles.len() * 3);
        for (tri, color, unlit) in &mesh.triangles {
            let Some(cs) = tri.iter().map(|p| clip(*p)).collect::<Option<Vec<_>>>() else {
                continue;
            };
            let shaded = shade(tri, *color, *unlit, eye);
            out.extend(cs.into_iter().map(|c| (c, shaded)));
        }
        out
    };
    let draw = |vertices: &[Vertex], color: &mut Buffer2d<u32>, depth: &mut Buffer2d<f32>| {
        Flat.draw::<rasterizer::Triangles<_, rasterizer::BackfaceCullingDisabled>, _>(
            vertices,
            color,
            Some(depth),
        );
    };
    // The fixtures first, from the cache when this thread drew the same
    // ones lately: drawing them, then the rest, in separate passes gives
    // the same pixels as one pass, since triangles are drawn in order.
    let fixtures = vertices(&layers.fixtures);
    let (mut color, mut depth) = FIXTURES.with_borrow_mut(|cache| {
        cache.get_or_draw([w, h], fixtures, |vertices| {
            let bg = ((BACKGROUND[0] as u32) << 16)
                | ((BACKGROUND[1] as u32) << 8)
                | BACKGROUND[2] as u32;
            let mut color = Buffer2d::new([w, h], bg);
            let mut depth = Buffer2d::new([w, h], f32::INFINITY);
            draw(vertices, &mut color, &mut depth);
            (color, depth)
        })
    });
    draw(&vertices(&layers.objects), &mut color, &mut depth);
    // Markers are tested against the surroundings only: the robot's own
    // links do not hide them (a trained pose model finds a joint behind the
    // arm it belongs to), but the table and the objects do.
    let mut surroundings_depth = Buffer2d::new([w, h], f32::INFINITY);
    surroundings_depth.as_mut().copy_from_slice(depth.as_ref());
    if draw_robot {
        draw(&vertices(&layers.robot), &mut color, &mut depth);
    }
    draw(
        &vertices(&layers.markers),
        &mut color,
        &mut surroundings_depth,
    );
    color
}

/// A vertex as the rasteriser takes it: clip coordinates and a colour.
type Vertex = ([f32; 4], (f32, f32, f32));

/// Drawn fixtures, newest first: keyed by the image size and the exact
/// vertices drawn, so a hit gives the very pixels drawing would.
#[derive(Default)]
struct FixturesCache {
    entries: Vec<CachedFixtures>,
}

struct CachedFixtures {
    size: [usize; 2],
    vertices: Vec<Vertex>,
    color: Buffer2d<u32>,
    depth: Buffer2d<f32>,
}

impl FixturesCache {
    /// Enough for the cameras of one embodiment (one per view) on a thread.
    const ENTRIES: usize = 4;

    /// Copies of the colour and depth buffers of `vertices` drawn on an
    /// image of `size`, drawn by `draw` when not kept.
    fn get_or_draw(
        &mut self,
        size: [usize; 2],
        vertices: Vec<Vertex>,
        draw: impl FnOnce(&[Vertex]) -> (Buffer2d<u32>, Buffer2d<f32>),
    ) -> (Buffer2d<u32>, Buffer2d<f32>) {
        let found = self
            .entries
            .iter()
            .position(|e| e.size == size && e.vertices == vertices);
        let entry = match found {
            Some(i) => self.entries.remove(i),
            None => {
                let (color, depth) = draw(&vertices);
                CachedFixtures {
                    size,
                    vertices,
                    color,
                    depth,
                }
            }
        };
        let copies = (entry.color.clone(), entry.depth.clone());
        self.entries.insert(0, entry);
        self.entries.truncate(Self::ENTRIES);
        copies
    }
}

thread_local! {
    static FIXTURES: std::cell::RefCell<FixturesCache> = std::cell::RefCell::default();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_drawn_on_kept_fixtures_are_the_frames_drawn_afresh() {
        let e = pa_embodiment::shipped("ur3-bimanual").unwrap();
        for task in [crate::tasks::Task::WipeLiquid, crate::tasks::Task::PushCube] {
            for view in ["third-person", "egocentric"] {
                let named = e.named_camera(view).unwrap();
                let mut scene = task.initial_scene(&e, 3);
                let camera = e.place_camera(named, &scene.joints);
                let first = render(&e, &scene, &camera, RenderOptions::default());
                // The robot and the objects move, the fixtures stay.
                for q in scene.joints.iter_mut() {
                    *q += 0.05;
                }
                for o in scene.objects.iter_mut() {
                    o.position_m.x += 0.02;
                }
                let entries = || FIXTURES.with_borrow(|c| c.entries.len());
                let before = entries();
                let kept = render(&e, &scene, &camera, RenderOptions::default());
                assert_eq!(entries(), before, "the fixtures were kept, not drawn again");
                FIXTURES.with_borrow_mut(|c| c.entries.clear());
                let afresh = render(&e, &scene, &camera, RenderOptions::default());
                assert!(kept.rgb == afresh.rgb, "{task:?} from {view}");
                assert!(kept.rgb != first.rgb, "the frame changed");
            }
        }
    }

    #[test]
    fn rounding_matches_f32_round_on_every_channel_value() {
        // The floats on both sides of every half and whole from 0 to 255.
        for k in 0..=510u32 {
            let centre = k as f32 / 2.0;
            let mut up = centre;
            let mut down = centre;
            for _ in 0..64 {
                assert_eq!(round_non_negative(up), up.round() as u32, "{up}");
                up = f32::from_bits(up.to_bits() + 1);
                if down > 0.0 {
                    down = f32::from_bits(down.to_bits() - 1);
                    assert_eq!(round_non_negative(down), down.round() as u32, "{down}");
                }
            }
        }
        for i in 0..=1_000_000u32 {
            let x = i as f32 / 1_000_000.0 * 255.0;
            assert_eq!(round_non_negative(x), x.round() as u32, "{x}");
        }
    }
}
