use pa_core::Adapter;
use pa_sim::demo::{demonstrate, DemoNoise};
use pa_sim::*;
use rand::SeedableRng;
fn main() {
    let e = ur3::embodiment();
    let model = pa_adapter::AdapterModel::load(std::path::Path::new("data/adapters/ur3-bimanual/third-person/model.json")).unwrap();
    let adapter = pa_adapter::KeypointAdapter::new(&e, pa_adapter::marker_detector(&e), model).unwrap();
    let cam = e.camera("third-person").unwrap().clone();
    let mut tot = vec![0.0; 14]; let mut nfr = 0;
    for seed in 1..=10u64 {
        let scene = Task::PickCube.initial_scene(&e, seed);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let script = demonstrate(&e, &scene, Step::GraspCube, DemoNoise { level: 0.0 }, &mut rng).unwrap();
        let mut w = SimWorld::new(e.clone(), scene.clone());
        let fps = 16.0; let n = (script.duration_s() * fps) as usize + 1;
        let mut frames = vec![]; let mut truth = vec![]; let mut t = 0.0;
        for k in 0..n { let ft = k as f64 / fps; while t + world::STEP_S/2.0 < ft { w.step(&script.command_at(t)); t += world::STEP_S; }
            frames.push(render::render(&e, &w.snapshot(), &cam, Default::default())); truth.push(w.joints().to_vec()); }
        let out = adapter.video_to_trajectory(&pa_core::Video { frames, fps }).unwrap();
        let arm = demo::arm_for(&e, scene.objects[0].position_m.y);
        let last = n - 1;
        let tcp_true = e.tcp(arm, &truth[last]).w_axis.truncate();
        let tcp_pred = e.tcp(arm, &out.trajectory.positions[last]).w_axis.truncate();
        for k in 0..n { for j in 0..14 { tot[j] += (out.trajectory.positions[k][j] - truth[k][j]).abs(); } nfr += 1; }
        let missing: usize = out.keypoints_px[last].iter().filter(|k| k.is_none()).count();
        println!("seed {seed} arm {arm}: tcp err {:.3} m {:?} grip true {:.3} pred {:.3} missing {missing}", (tcp_pred - tcp_true).length(), tcp_pred - tcp_true, truth[last][arm*7+6], out.trajectory.positions[last][arm*7+6]);
    }
    println!("per joint MAE on demos: {:?}", tot.iter().map(|v| (v / nfr as f64 * 1000.0).round() / 1000.0).collect::<Vec<_>>());
}
