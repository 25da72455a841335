//! Embedding modpol with the host's own policy kind, learner and task: the
//! host registers `DiagGaussian`, `diag_rwr` and `throw_task` with its
//! `Runtime` (documented like the built-in functions, so `:help diag_rwr`
//! and `modpol doc` know them), then a script learns with them, checkpoints,
//! and saves the learned policy.
//!
//! Run with `cargo run --example embed_learner`.

mod ext;

use modpol::Runtime;

fn main() {
    let mut rt = Runtime::new();
    rt.extend(ext::register);
    let dir = std::env::temp_dir().join("modpol_embed_learner");
    rt.scope_mut().push("DIR", dir.display().to_string());
    let script = r#"
        let t = throw_task();
        let p = diag_gaussian([4.0, 0.6], 1, [0.5, 0.1]);
        let run = learn(t, p, diag_rwr(#{ beta: 0.5 }),
                        #{ iterations: 30, episodes: 60, seed: 1, checkpoint: DIR + "/run.json" });
        save(run.policy, DIR + "/policy.json");
        let h = run.history;
        print(`return ${run.curve.mean[0]} → ${run.curve.mean[30]}`);
        print(`mean miss in the last iteration: ${h[29].terms.miss} m`);
        print(`throws short / long: ${h[29].notes.side.short} / ${h[29].notes.side.long}`);
        print(`throw for d = 2 m: ${run.policy.mean([2.0])}`);
    "#;
    if let Err(e) = std::fs::create_dir_all(&dir)
        .map_err(|e| e.to_string())
        .and_then(|_| rt.eval(script).map(|_| ()).map_err(|e| e.to_string()))
    {
        eprintln!("{e}");
        std::process::exit(1);
    }
}
