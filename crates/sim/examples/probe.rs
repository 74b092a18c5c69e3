use pa_sim::demo::{demonstrate, DemoNoise};
use pa_sim::*;
use rand::SeedableRng;
fn main() {
    let noise: f64 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(0.0);
    for task in Task::ALL {
        let mut ok = 0;
        for seed in 1..=10u64 {
            let e = ur3::embodiment();
            let mut w = SimWorld::new(e.clone(), task.initial_scene(&e, seed));
            w.settle(30);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut log = vec![];
            for step in task.plan(&w.snapshot()) {
                let script = match demonstrate(&e, &w.snapshot(), step, DemoNoise { level: noise }, &mut rng) { Ok(s) => s, Err(er) => { log.push(er); break } };
                let n = (script.duration_s() / world::STEP_S) as usize + 50;
                for k in 0..n { log.extend(w.step(&script.command_at(k as f64 * world::STEP_S))); }
                log.push(format!("{} done={}", step.name(), task.step_done(step, &w.snapshot())));
            }
            let s = w.snapshot();
            let success = task.success(&s);
            ok += success as usize;
            if seed <= 3 || !success { println!("{:?} seed {seed}: success {success} obj {:?} {:?}", task, s.objects[0].position_m, log); }
            if seed == 1 {
                let cam = e.camera("third-person").unwrap();
                let img = render::render(&e, &s, cam, Default::default());
                image::RgbImage::from_raw(img.width, img.height, img.rgb).unwrap().save(format!("/tmp/{}.png", task.id())).unwrap();
            }
        }
        println!("{:?}: {ok}/10", task);
    }
}
