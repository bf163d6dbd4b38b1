//! A fixed-rate (open-loop) HTTP load generator, the measurement of docs/measurements.md: request `i`
//! is due at `t0 + i / rate` whatever the answers before it did, and its latency is counted from
//! when it was due, not from when a connection got round to sending it, so a stall shows as the
//! queue it causes (the correction wrk2 makes for "coordinated omission"; wrk2 is not in Debian).
//!
//! ```sh
//! cargo run --release --example fixed_rate -- URL[,URL…] RATE SECONDS BODY_FILE [CONNECTIONS]
//! ```
//!
//! POSTs the JSON in `BODY_FILE` to each URL in turn (several URLs spread the load over
//! replicas), `RATE` requests per second for `SECONDS`, over `CONNECTIONS` keep-alive connections
//! (default 64: enough that every due request finds a free one at the rates measured here).
//! Prints one line: offered and achieved rate, p50, p99, p99.9 and max latency, non-2xx answers
//! and socket errors. Exits non-zero if any answer was not 2xx or any request failed.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

fn usage() -> ! {
    eprintln!("usage: fixed_rate URL[,URL…] RATE SECONDS BODY_FILE [CONNECTIONS]");
    std::process::exit(2)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 4 {
        usage();
    }
    let urls: Vec<String> = args[0].split(',').map(str::to_string).collect();
    let rate: f64 = args[1].parse().unwrap_or_else(|_| usage());
    let seconds: f64 = args[2].parse().unwrap_or_else(|_| usage());
    let body = std::fs::read_to_string(&args[3]).unwrap_or_else(|e| {
        eprintln!("{}: {e}", args[3]);
        std::process::exit(2)
    });
    let conns: usize = args
        .get(4)
        .map(|c| c.parse().unwrap_or_else(|_| usage()))
        .unwrap_or(64);
    let positive = |x: f64| x.is_finite() && x > 0.0;
    if !positive(rate) || !positive(seconds) || conns == 0 {
        usage();
    }
    let total = (rate * seconds).round() as usize;
    let next = Arc::new(AtomicUsize::new(0));
    let non_2xx = Arc::new(AtomicU64::new(0));
    let errors = Arc::new(AtomicU64::new(0));
    let latencies = Arc::new(Mutex::new(Vec::<f64>::with_capacity(total)));
    let t0 = Instant::now() + Duration::from_millis(200);
    let threads: Vec<_> = (0..conns)
        .map(|_| {
            let (next, non_2xx, errors, latencies) = (
                next.clone(),
                non_2xx.clone(),
                errors.clone(),
                latencies.clone(),
            );
            let (urls, body) = (urls.clone(), body.clone());
            std::thread::spawn(move || {
                let agent = ureq::Agent::config_builder()
                    .http_status_as_error(false)
                    .timeout_global(Some(Duration::from_secs(30)))
                    .build()
                    .new_agent();
                let mut mine = Vec::new();
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= total {
                        break;
                    }
                    let due = t0 + Duration::from_secs_f64(i as f64 / rate);
                    let now = Instant::now();
                    if due > now {
                        std::thread::sleep(due - now);
                    }
                    let url = &urls[i % urls.len()];
                    let res = agent
                        .post(url)
                        .header("content-type", "application/json")
                        .send(body.as_str());
                    match res {
                        Ok(mut r) => {
                            let _ = r.body_mut().read_to_vec();
                            if !r.status().is_success() {
                                non_2xx.fetch_add(1, Ordering::Relaxed);
                            }
                        }
                        Err(_) => {
                            errors.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    mine.push(due.elapsed().as_secs_f64() * 1e3);
                }
                latencies.lock().expect("latencies").extend(mine);
            })
        })
        .collect();
    for t in threads {
        let _ = t.join();
    }
    let took = t0.elapsed().as_secs_f64();
    let mut l = std::mem::take(&mut *latencies.lock().expect("latencies"));
    l.sort_by(f64::total_cmp);
    let q = |p: f64| l.get(((l.len() as f64 * p) as usize).min(l.len().saturating_sub(1)));
    let ms = |v: Option<&f64>| v.map_or("-".to_string(), |v| format!("{v:.2} ms"));
    let (bad, err) = (
        non_2xx.load(Ordering::Relaxed),
        errors.load(Ordering::Relaxed),
    );
    println!(
        "offered {rate:.0}/s for {seconds:.0} s over {conns} connections to {} URL(s): {} requests, achieved {:.0}/s, p50 {}, p99 {}, p99.9 {}, max {}, non-2xx {bad}, errors {err}",
        urls.len(),
        l.len(),
        l.len() as f64 / took,
        ms(q(0.5)),
        ms(q(0.99)),
        ms(q(0.999)),
        ms(l.last()),
    );
    if bad > 0 || err > 0 {
        std::process::exit(1);
    }
}
