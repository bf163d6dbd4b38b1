//! A throw-away PostgreSQL cluster for the tests, and the choice of engine a test runs on.
//!
//! A test under `pg::` (tests/service/main.rs: the tests of `api`, `queries`, `restart` and
//! `studies_api` again, the same source included by `#[path]`) runs every service it starts on
//! PostgreSQL, one fresh database per test, in a cluster of the test process: `initdb` on a temp
//! directory (as the `postgres` user when the tests run as root: initdb refuses root),
//! `pg_ctl start` on a loopback port with its socket in that directory, and a detached watchdog
//! that stops the cluster and removes the directory once the test process is gone (however it
//! ends). Without PostgreSQL's binaries (`/usr/lib/postgresql/*/bin/initdb`) each such test says
//! SKIPPED, counted, and passes ([`skipped`]), unless `RAILWIM_REQUIRE_POSTGRES=1` (CI sets it),
//! which makes the absence a failure.

use std::io::Write;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

/// Whether this test runs its services on PostgreSQL: its path starts with `pg::`. The test
/// harness names each test's thread after the test's path.
pub fn on_postgres() -> bool {
    std::thread::current()
        .name()
        .is_some_and(|n| n.starts_with("pg::"))
}

fn required() -> bool {
    std::env::var("RAILWIM_REQUIRE_POSTGRES").is_ok_and(|v| v == "1")
}

/// Whether this test is to be skipped: it runs on PostgreSQL (its path starts with `pg::`), and
/// PostgreSQL is not installed. Says SKIPPED with the test's name and how many were skipped so
/// far. With `RAILWIM_REQUIRE_POSTGRES=1` a missing PostgreSQL fails the test instead.
pub fn skipped() -> bool {
    on_postgres() && skipped_without_postgres()
}

/// Whether a test that always needs PostgreSQL (replicas) is to be skipped: as [`skipped`].
pub fn skipped_without_postgres() -> bool {
    static SKIPPED: AtomicU64 = AtomicU64::new(0);
    if find_bin().is_some() {
        return false;
    }
    assert!(
        !required(),
        "RAILWIM_REQUIRE_POSTGRES=1 but PostgreSQL is not installed (no /usr/lib/postgresql/*/bin/initdb; apt-get install -y postgresql)"
    );
    let n = SKIPPED.fetch_add(1, Ordering::Relaxed) + 1;
    // Straight to stderr: the test harness captures only print!/eprint!.
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED {}: PostgreSQL is not installed (no /usr/lib/postgresql/*/bin/initdb; apt-get install -y postgresql, or set RAILWIM_REQUIRE_POSTGRES=1 to make this a failure) [{n} skipped so far]",
        std::thread::current().name().unwrap_or("a test")
    );
    true
}

/// A running cluster: where its client programs are and the port it listens on.
pub struct Cluster {
    pub bin: PathBuf,
    pub port: u16,
    /// Its directory (data, socket, log); removed by the watchdog at exit.
    pub dir: PathBuf,
}

/// The newest installed PostgreSQL's `bin` directory holding `initdb`.
fn find_bin() -> Option<PathBuf> {
    let mut found: Vec<(u32, PathBuf)> = std::fs::read_dir("/usr/lib/postgresql")
        .ok()?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let v: u32 = e.file_name().to_str()?.parse().ok()?;
            let bin = e.path().join("bin");
            bin.join("initdb").is_file().then_some((v, bin))
        })
        .collect();
    found.sort();
    found.pop().map(|(_, b)| b)
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap_or(false)
}

/// A command of the server's own programs, run as `postgres` when we are root.
fn as_server_user(root: bool, program: &Path) -> Command {
    if root {
        let mut c = Command::new("runuser");
        c.args(["-u", "postgres", "--"]).arg(program);
        c
    } else {
        Command::new(program)
    }
}

fn run(mut c: Command, what: &str) -> Result<(), String> {
    let out = c.output().map_err(|e| format!("{what}: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{what}: {}\n{}{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ))
    }
}

fn start(bin: PathBuf) -> Result<Cluster, String> {
    let root = is_root();
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let dir = std::env::temp_dir().join(format!("railwim-pg-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    if root {
        let mut c = Command::new("chown");
        c.arg("postgres:postgres").arg(&dir);
        run(c, "chown postgres")?;
    }
    let data = dir.join("data");
    let mut initdb = as_server_user(root, &bin.join("initdb"));
    initdb.arg("-D").arg(&data).args([
        "-A",
        "trust",
        "-U",
        "postgres",
        "-E",
        "UTF8",
        "--locale=C",
        "--no-sync",
    ]);
    run(initdb, "initdb")?;
    let port = TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map_err(|e| format!("a free port: {e}"))?
        .port();
    // Durability against a crash of PostgreSQL itself is not what these tests look at (they kill
    // railwim, never the database): fsync off keeps them fast on a shared disk.
    let opts = format!(
        "-p {port} -k {} -c listen_addresses=127.0.0.1 -c max_connections=300 -c fsync=off",
        dir.display()
    );
    let mut pg_ctl = as_server_user(root, &bin.join("pg_ctl"));
    pg_ctl
        .arg("-D")
        .arg(&data)
        .arg("-l")
        .arg(dir.join("log"))
        .args(["-w", "-t", "60", "-o", &opts, "start"]);
    if let Err(e) = run(pg_ctl, "pg_ctl start") {
        let log = std::fs::read_to_string(dir.join("log")).unwrap_or_default();
        return Err(format!("{e}\n{log}"));
    }
    // The watchdog: in a session of its own (so a ctrl-c of the tests does not kill it first),
    // it waits for this process to end, however it ends, then stops the cluster and removes it.
    let stop = format!(
        "{}'{}' -D '{}' -m immediate -w stop",
        if root { "runuser -u postgres -- " } else { "" },
        bin.join("pg_ctl").display(),
        data.display()
    );
    let script = format!(
        "while kill -0 {parent} 2>/dev/null; do sleep 1; done; {stop} >/dev/null 2>&1; rm -rf '{dir}'",
        parent = std::process::id(),
        dir = dir.display(),
    );
    Command::new("setsid")
        .args(["sh", "-c", &script])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| format!("the cluster's watchdog: {e}"))?;
    Ok(Cluster { bin, port, dir })
}

/// The cluster of this test process, started on first use. A test that needs it has asked
/// [`skipped`] first.
pub fn cluster() -> &'static Cluster {
    static CLUSTER: OnceLock<Result<Cluster, String>> = OnceLock::new();
    let c = CLUSTER.get_or_init(|| match find_bin() {
        Some(bin) => start(bin),
        None => Err(
            "PostgreSQL is not installed (no /usr/lib/postgresql/*/bin/initdb; apt-get install -y postgresql)"
                .into(),
        ),
    });
    match c {
        Ok(c) => c,
        Err(e) => panic!("could not start a PostgreSQL cluster: {e}"),
    }
}

/// A new, empty database in this process's cluster; its `postgres://` URL.
pub fn fresh_database(tag: &str) -> String {
    static N: AtomicU64 = AtomicU64::new(0);
    let c = cluster();
    let clean: String = tag
        .chars()
        .map(|ch| {
            if ch.is_ascii_alphanumeric() {
                ch.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .take(40)
        .collect();
    let name = format!("t{}_{clean}", N.fetch_add(1, Ordering::Relaxed));
    let mut createdb = Command::new(c.bin.join("createdb"));
    createdb
        .args([
            "-h",
            "127.0.0.1",
            "-p",
            &c.port.to_string(),
            "-U",
            "postgres",
        ])
        .arg(&name);
    run(createdb, "createdb").unwrap_or_else(|e| panic!("{e}"));
    format!("postgres://postgres@127.0.0.1:{}/{name}", c.port)
}

/// A database URL for a test: a fresh PostgreSQL database for a test under `pg::`, else a SQLite file
/// `file` in `dir`.
pub fn test_db(dir: &Path, file: &str) -> String {
    if on_postgres() {
        fresh_database(file)
    } else {
        format!("sqlite://{}", dir.join(file).display())
    }
}
