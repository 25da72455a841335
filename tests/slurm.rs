//! A real SLURM cluster: slurmctld and slurmd on this machine with a
//! slurm.conf generated into a temporary folder, a 4-task array of a small
//! sweep submitted with `modpol submit`, and its store compared with a local
//! unsharded run of the same sweep, bit for bit. Skipped, with the reason
//! printed, where SLURM is not installed (`apt-get install slurm-wlm munge`)
//! or the test does not run as root (the daemons need it); `.ci/run`
//! installs the packages, so CI runs it.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const SWEEP: &str = r#"
let task = contextual_quadratic(#{ context_dim: 2, param_dim: 3, seed: 1 });
let policy = linear_gaussian(#{ mean: zeros(3), std: 1.0, context_dim: 2, features: "linear" });
sweep(#{ name: "cluster", grid: #{ epsilon: [0.5, 1.0, 2.0] }, repetitions: 3, seed: 4, out: ARGS[0] },
      |cfg, seed| learn(task, policy, reps(#{ epsilon: cfg.epsilon }),
                        #{ iterations: 2, episodes: 12, seed: seed, eval_episodes: 5 }));
"#;

fn on_path(prog: &str) -> bool {
    std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).any(|d| d.join(prog).is_file()))
        .unwrap_or(false)
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The daemons of the test cluster, stopped by the pids in their pid files
/// when the test ends (also when it fails).
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for f in ["slurmd.pid", "slurmctld.pid", "munged.pid"] {
            if let Ok(pid) = std::fs::read_to_string(self.dir.join(f)) {
                let _ = Command::new("kill").arg(pid.trim()).status();
            }
        }
    }
}

impl Cluster {
    fn cmd(&self, prog: &str) -> Command {
        let mut c = Command::new(prog);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn start(dir: &Path) -> Result<Cluster, String> {
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map_err(|e| e.to_string())?
            .trim()
            .to_string();
        for d in ["state", "spool", "logs"] {
            std::fs::create_dir_all(dir.join(d)).unwrap();
        }
        // Ports of our own, so that another cluster on the machine is not disturbed.
        let port = 20000 + (std::process::id() % 20000) as u16;
        let d = dir.display();
        let conf = format!(
            "ClusterName=modpoltest\n\
             SlurmctldHost={host}\n\
             SlurmctldPort={port}\n\
             SlurmdPort={}\n\
             SlurmUser=root\n\
             AuthType=auth/munge\n\
             AuthInfo=socket={d}/munge.sock\n\
             StateSaveLocation={d}/state\n\
             SlurmdSpoolDir={d}/spool\n\
             SlurmctldPidFile={d}/slurmctld.pid\n\
             SlurmdPidFile={d}/slurmd.pid\n\
             SlurmctldLogFile={d}/slurmctld.log\n\
             SlurmdLogFile={d}/slurmd.log\n\
             ProctrackType=proctrack/linuxproc\n\
             TaskPlugin=task/none\n\
             SelectType=select/cons_tres\n\
             SelectTypeParameters=CR_CPU\n\
             JobAcctGatherType=jobacct_gather/none\n\
             AccountingStorageType=accounting_storage/none\n\
             MpiDefault=none\n\
             ReturnToService=2\n\
             NodeName={host} CPUs=2 State=UNKNOWN\n\
             PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
            port + 1
        );
        let conf_path = dir.join("slurm.conf");
        std::fs::write(&conf_path, conf).unwrap();
        let cluster = Cluster {
            dir: dir.to_path_buf(),
            conf: conf_path.clone(),
        };
        // A munged of our own, with its own key and socket in the folder
        // (munged wants the folder to be searchable by everyone).
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o711)).unwrap();
        let o = Command::new("mungekey")
            .args(["-c", "-k"])
            .arg(dir.join("munge.key"))
            .output()
            .map_err(|e| format!("mungekey: {e}"))?;
        if !o.status.success() {
            return Err(format!("mungekey failed: {}", text(&o.stderr)));
        }
        let o = Command::new("munged")
            .arg(format!("--socket={d}/munge.sock"))
            .arg(format!("--pid-file={d}/munged.pid"))
            .arg(format!("--log-file={d}/munged.log"))
            .arg(format!("--seed-file={d}/munged.seed"))
            .arg(format!("--key-file={d}/munge.key"))
            .output()
            .map_err(|e| format!("munged: {e}"))?;
        if !o.status.success() {
            return Err(format!("munged did not start: {}", text(&o.stderr)));
        }
        for daemon in ["slurmctld", "slurmd"] {
            let o = cluster
                .cmd(daemon)
                .arg("-f")
                .arg(&conf_path)
                .output()
                .map_err(|e| format!("{daemon}: {e}"))?;
            if !o.status.success() {
                return Err(format!("{daemon} did not start: {}", text(&o.stderr)));
            }
        }
        // Wait until the node takes jobs.
        let t0 = Instant::now();
        loop {
            let o = cluster.cmd("sinfo").args(["-h", "-o", "%t"]).output();
            if let Ok(o) = o {
                let s = text(&o.stdout);
                if s.trim() == "idle" {
                    break;
                }
            }
            if t0.elapsed() > Duration::from_secs(60) {
                let log = std::fs::read_to_string(dir.join("slurmctld.log")).unwrap_or_default();
                return Err(format!(
                    "the node did not become idle in 60 s; slurmctld.log:\n{log}"
                ));
            }
            std::thread::sleep(Duration::from_millis(300));
        }
        Ok(cluster)
    }
}

fn modpol() -> Command {
    Command::new(env!("CARGO_BIN_EXE_modpol"))
}

fn ok(o: &Output, what: &str) {
    assert!(
        o.status.success(),
        "{what}: {}\n{}",
        text(&o.stdout),
        text(&o.stderr)
    );
}

#[test]
fn a_job_array_on_a_local_slurm_cluster_equals_a_local_run() {
    for prog in [
        "sbatch",
        "squeue",
        "sinfo",
        "slurmctld",
        "slurmd",
        "munged",
        "mungekey",
    ] {
        if !on_path(prog) {
            println!("skipped: `{prog}` is not installed (apt-get install slurm-wlm munge)");
            return;
        }
    }
    let uid = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .and_then(|l| l.split_whitespace().nth(1).map(str::to_string))
        })
        .unwrap_or_default();
    if uid != "0" {
        println!("skipped: the test cluster's daemons need root (uid is {uid})");
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let cluster = match Cluster::start(d.path()) {
        Ok(c) => c,
        Err(e) => panic!("SLURM is installed but the test cluster did not start: {e}"),
    };
    let script = d.path().join("sweep.rhai");
    std::fs::write(&script, SWEEP).unwrap();
    let store = d.path().join("store");
    let o = modpol()
        .current_dir(d.path())
        .env("SLURM_CONF", &cluster.conf)
        .args([
            "submit",
            "sweep.rhai",
            "--array",
            "4",
            "--cpus",
            "1",
            "--logs",
        ])
        .arg(d.path().join("logs"))
        .arg("--")
        .arg(&store)
        .output()
        .unwrap();
    ok(&o, "modpol submit");
    let out = text(&o.stdout);
    let id = out
        .strip_prefix("submitted job array ")
        .and_then(|r| r.split_whitespace().next())
        .unwrap_or_else(|| panic!("no job id in: {out}"))
        .to_string();
    let t0 = Instant::now();
    loop {
        let q = cluster
            .cmd("squeue")
            .args(["-h", "-j", &id])
            .output()
            .unwrap();
        if q.status.success() && text(&q.stdout).trim().is_empty() {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(180),
            "the array did not finish in 180 s: {}",
            text(&q.stdout)
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    // Each task wrote its log next to the others.
    let logs: Vec<_> = std::fs::read_dir(d.path().join("logs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".err"))
        .collect();
    assert_eq!(logs.len(), 4, "{logs:?}");
    let st = modpol()
        .args(["sweep", "status"])
        .arg(&store)
        .output()
        .unwrap();
    ok(&st, "sweep status");
    assert!(
        text(&st.stdout).contains("9 runs: 9 done"),
        "{}",
        text(&st.stdout)
    );
    // The hosts in the sidecars say where the runs went; the results must
    // not depend on it.
    let local = d.path().join("local");
    let o = modpol()
        .arg("--quiet")
        .arg("run")
        .arg(&script)
        .arg(&local)
        .output()
        .unwrap();
    ok(&o, "local run");
    assert_eq!(common::store_files(&store), common::store_files(&local));
    for s in [&store, &local] {
        ok(
            &modpol().args(["sweep", "collect"]).arg(s).output().unwrap(),
            "collect",
        );
    }
    assert_eq!(
        std::fs::read(store.join("results.json")).unwrap(),
        std::fs::read(local.join("results.json")).unwrap()
    );
}
