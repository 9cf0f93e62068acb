//! The Slurm round trip on a real single-node cluster started by this test: munged,
//! slurmctld and slurmd with a slurm.conf for the local host (state, spool, logs and the
//! munge socket in a temporary directory, ports picked free), `sweep --emit slurm`, `sbatch
//! --wait`, `sweep collect`, and the collected state hashes compared with a local run of the
//! same sweep. The daemons are stopped by their process ids, also when the test fails. If
//! Slurm or munge is missing or a daemon does not come up, the test fails and says why.

mod common;

use common::{mesofrac, stderr, stdout};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Daemons this test started; dropped = stopped (SIGTERM, then SIGKILL), newest first.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    children: Vec<(&'static str, Child)>,
    /// Name of the batch job to cancel before the daemons stop (a failure while it runs).
    job: Option<String>,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        if let Some(j) = &self.job {
            let _ = Command::new("scancel").arg(format!("--name={j}")).env("SLURM_CONF", &self.conf).status();
            std::thread::sleep(Duration::from_millis(500));
        }
        while let Some((name, mut c)) = self.children.pop() {
            unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGTERM) };
            let t0 = Instant::now();
            while c.try_wait().ok().flatten().is_none() {
                if t0.elapsed() > Duration::from_secs(10) {
                    eprintln!("{name} (pid {}) did not stop on SIGTERM: SIGKILL", c.id());
                    let _ = c.kill();
                    let _ = c.wait();
                    break;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    }
}

impl Cluster {
    /// Tail of a daemon's log, for failure messages.
    fn log(&self, name: &str) -> String {
        let t = std::fs::read_to_string(self.dir.join(format!("{name}.log"))).unwrap_or_default();
        let lines: Vec<&str> = t.lines().collect();
        lines[lines.len().saturating_sub(15)..].join("\n")
    }

    fn spawn(&mut self, name: &'static str, cmd: &mut Command) {
        let log = std::fs::File::create(self.dir.join(format!("{name}.out"))).unwrap();
        let child = cmd
            .env("SLURM_CONF", &self.conf)
            .stdin(Stdio::null())
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
        self.children.push((name, child));
    }

    /// Fails with the daemon's output if one of them has exited.
    fn check_alive(&mut self) {
        for (name, c) in &mut self.children {
            if let Ok(Some(st)) = c.try_wait() {
                let out = std::fs::read_to_string(self.dir.join(format!("{name}.out"))).unwrap_or_default();
                let log = std::fs::read_to_string(self.dir.join(format!("{name}.log"))).unwrap_or_default();
                panic!("{name} exited ({st}) while the test needs it:\n{out}\n{log}");
            }
        }
    }

    fn slurm(&self, prog: &str, args: &[&str]) -> std::process::Output {
        Command::new(prog).args(args).env("SLURM_CONF", &self.conf).output().unwrap_or_else(|e| panic!("{prog}: {e}"))
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn short_hostname() -> String {
    let mut buf = [0u8; 256];
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr() as *mut libc::c_char, buf.len()) };
    assert_eq!(rc, 0, "gethostname failed");
    let s = String::from_utf8_lossy(&buf[..buf.iter().position(|&b| b == 0).unwrap_or(buf.len())]).into_owned();
    s.split('.').next().unwrap().to_string()
}

fn need(programs: &[&str]) {
    let missing: Vec<&str> = programs
        .iter()
        .copied()
        .filter(|p| !std::env::var_os("PATH").is_some_and(|path| std::env::split_paths(&path).chain([PathBuf::from("/usr/sbin")]).any(|d| d.join(p).is_file())))
        .collect();
    assert!(
        missing.is_empty(),
        "Slurm round trip impossible on this machine: {missing:?} not installed; `.ci/run` installs Debian's slurm-wlm and munge (apt-get install -y slurm-wlm munge)"
    );
}

fn which(p: &str) -> PathBuf {
    for d in std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default()).chain([PathBuf::from("/usr/sbin")]) {
        if d.join(p).is_file() {
            return d.join(p);
        }
    }
    panic!("{p} not found")
}

fn slurm_conf(dir: &Path, host: &str, ports: (u16, u16)) -> String {
    let d = dir.display();
    format!(
        "ClusterName=mesofractest\nSlurmctldHost={host}(127.0.0.1)\nSlurmctldPort={}\nSlurmdPort={}\n\
         SlurmUser=root\nSlurmdUser=root\nAuthType=auth/munge\nCredType=cred/munge\nAuthInfo=socket={d}/munge/munge.socket\n\
         StateSaveLocation={d}/state\nSlurmdSpoolDir={d}/spool\nSlurmctldPidFile={d}/slurmctld.pid\nSlurmdPidFile={d}/slurmd.pid\n\
         SlurmctldLogFile={d}/slurmctld.log\nSlurmdLogFile={d}/slurmd.log\n\
         ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nSelectType=select/cons_tres\nSelectTypeParameters=CR_Core\n\
         SchedulerType=sched/builtin\nJobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n\
         MpiDefault=none\nReturnToService=2\nSlurmdParameters=config_overrides\nMailProg=/bin/true\n\
         NodeName={host} NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN\nPartitionName=mesofrac Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
        ports.0, ports.1
    )
}

/// Starts munged, slurmctld and slurmd; returns once the node is idle.
fn start_cluster() -> (tempfile::TempDir, Cluster) {
    need(&["munged", "slurmctld", "slurmd", "sbatch", "sinfo", "scancel"]);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().to_path_buf();
    for d in ["munge", "state", "spool"] {
        std::fs::create_dir_all(dir.join(d)).unwrap();
    }
    let host = short_hostname();
    let conf = dir.join("slurm.conf");
    std::fs::write(&conf, slurm_conf(&dir, &host, (free_port(), free_port()))).unwrap();
    let mut cl = Cluster { dir: dir.clone(), conf: conf.clone(), children: Vec::new(), job: None };
    // a munge key of our own (1 KiB of random bytes, mode 0600)
    let key = dir.join("munge/munge.key");
    let mut f = std::fs::File::open("/dev/urandom").expect("/dev/urandom");
    let mut k = vec![0u8; 1024];
    std::io::Read::read_exact(&mut f, &mut k).unwrap();
    std::fs::write(&key, &k).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();
    std::fs::set_permissions(dir.join("munge"), std::fs::Permissions::from_mode(0o711)).unwrap();
    let m = |f: &str| dir.join("munge").join(f).display().to_string();
    cl.spawn(
        "munged",
        Command::new(which("munged"))
            .args(["-F", "-f"])
            .arg(format!("--socket={}", m("munge.socket")))
            .arg(format!("--key-file={}", m("munge.key")))
            .arg(format!("--log-file={}", dir.join("munged.log").display()))
            .arg(format!("--pid-file={}", m("munged.pid")))
            .arg(format!("--seed-file={}", m("munged.seed"))),
    );
    wait_for(&mut cl, "munged to create its socket", 15, |_| dir.join("munge/munge.socket").exists());
    cl.spawn("slurmctld", Command::new(which("slurmctld")).args(["-D", "-f"]).arg(&conf));
    cl.spawn("slurmd", Command::new(which("slurmd")).args(["-D", "-N", &host, "-f"]).arg(&conf));
    wait_for(&mut cl, "the node to be idle (sinfo)", 90, |c| {
        let o = c.slurm("sinfo", &["-h", "-N", "-o", "%T"]);
        String::from_utf8_lossy(&o.stdout).trim() == "idle"
    });
    (tmp, cl)
}

fn wait_for(cl: &mut Cluster, what: &str, secs: u64, ok: impl Fn(&Cluster) -> bool) {
    let t0 = Instant::now();
    while !ok(cl) {
        cl.check_alive();
        if t0.elapsed() > Duration::from_secs(secs) {
            panic!(
                "timed out after {secs} s waiting for {what}\nslurmctld log:\n{}\nslurmd log:\n{}\nmunged log:\n{}",
                cl.log("slurmctld"),
                cl.log("slurmd"),
                cl.log("munged")
            );
        }
        std::thread::sleep(Duration::from_millis(250));
    }
}

/// final_state_hash per case id from results.csv.
fn hashes(out: &Path) -> Vec<(String, String)> {
    let text = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (i, h) = (head.iter().position(|x| *x == "id").unwrap(), head.iter().position(|x| *x == "final_state_hash").unwrap());
    lines.map(|l| l.split(',').collect::<Vec<_>>()).map(|f| (f[i].to_string(), f[h].to_string())).collect()
}

#[test]
fn slurm_job_array_gives_the_local_hashes() {
    let t0 = Instant::now();
    let work = tempfile::tempdir().unwrap();
    let w = work.path();
    let base = mesofrac::builders::small_scene_text(5, 100.0);
    std::fs::write(w.join("base.toml"), base).unwrap();
    std::fs::write(
        w.join("s.toml"),
        "scene = \"base.toml\"\nname = \"slurm test\"\n\"loading.strain_rate\" = [100.0, 300.0]\n[set]\n\"loading.max_steps\" = 300\n",
    )
    .unwrap();
    let sweep = w.join("s.toml");
    let (local, array) = (w.join("local"), w.join("array"));
    let o = mesofrac(&["sweep", sweep.to_str().unwrap(), "--out", local.to_str().unwrap(), "--jobs", "2"]);
    assert_eq!(o.status.code(), Some(0), "local sweep: {}", stderr(&o));
    let o = mesofrac(&["sweep", sweep.to_str().unwrap(), "--out", array.to_str().unwrap(), "--emit", "slurm", "--cpus", "1"]);
    assert_eq!(o.status.code(), Some(0), "emit: {}", stderr(&o));

    let (_tmp, mut cl) = start_cluster();
    let started = t0.elapsed();
    let script = array.join("slurm.sh");
    cl.job = Some("mesofrac-slurm_test".into());
    let mut sb = Command::new("sbatch")
        .args(["--wait", "--parsable"])
        .arg(&script)
        .env("SLURM_CONF", &cl.conf)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("sbatch");
    let t_sub = Instant::now();
    let status = loop {
        if let Some(st) = sb.try_wait().unwrap() {
            break st;
        }
        cl.check_alive();
        if t_sub.elapsed() > Duration::from_secs(300) {
            let q = cl.slurm("squeue", &["-h"]);
            let _ = sb.kill();
            panic!("the job array did not finish in 300 s; squeue:\n{}\nslurmctld log:\n{}", stdout(&q), cl.log("slurmctld"));
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let out = sb.wait_with_output().unwrap();
    let logs: String = std::fs::read_dir(array.join("slurm"))
        .map(|r| r.flatten().map(|e| std::fs::read_to_string(e.path()).unwrap_or_default()).collect())
        .unwrap_or_default();
    assert!(status.success(), "sbatch --wait: {status}\n{}{}\ntask logs:\n{logs}\nslurmd log:\n{}", stdout(&out), stderr(&out), cl.log("slurmd"));
    let c = mesofrac(&["sweep", "collect", array.to_str().unwrap()]);
    assert_eq!(c.status.code(), Some(0), "collect: {}{}", stdout(&c), stderr(&c));
    let (hl, ha) = (hashes(&local), hashes(&array));
    assert_eq!(hl.len(), 2);
    assert!(hl.iter().all(|h| h.1.len() == 64), "{hl:?}");
    assert_eq!(ha, hl, "the cluster's state hashes differ from the local run's");
    drop(cl);
    eprintln!("slurm round trip: cluster up after {:.1} s, whole test {:.1} s", started.as_secs_f64(), t0.elapsed().as_secs_f64());
}
