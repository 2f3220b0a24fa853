//! The station page in a real browser: Debian's chromium-headless-shell loads it from
//! `sitl serve` and is driven over the DevTools protocol (a small CDP client on a
//! WebSocket). Checks that live values change; that the scene draws the run's bay (the box
//! to pick where the model has it); that a lever key moves the trolley only while the scene
//! has the focus, and Space presses a focused button; that freeze freezes the model; that a
//! second page is view-only and never moves a held lever; that a fault button lights from
//! the bus (a click's injection, a scenario's injection and its clearing) and clear faults +
//! reset after an e-stop reaches Ready; that the run choice restarts the cab with a drill
//! and a drill's name stays text; that a trainee signed in from the page is recorded and
//! the session opens as a replay (marked, the drill's scene, paused and sped up from its
//! timeline); the layout at 1024 px and at twice the pixel density; and that a lost stream
//! greys the page. Measures the display frame interval and the
//! lever-key-to-state latency, and saves a screenshot.
//!
//! Skips with a message when the browser is missing, unless HIL_BROWSER_REQUIRED=1 (CI).

use base64::Engine as _;
use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read};
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;

/// Kills the child and everything in its process group when dropped: Debian's browser
/// command is a wrapper, and killing only it left the browser running on its own.
struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let group = format!("-{}", self.0.id());
        let _ = Command::new("kill").args(["-KILL", "--", &group]).status();
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn browser() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("HIL_BROWSER") {
        return Some(PathBuf::from(p));
    }
    ["/usr/bin/chromium-headless-shell", "/usr/lib/chromium/chromium-headless-shell", "/usr/bin/chromium"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists())
}

/// The first stderr line starting with `prefix`, the rest of stderr drained meanwhile.
fn line_with(child: &mut Child, prefix: &str) -> Result<String, String> {
    let err = child.stderr.take().ok_or("no stderr")?;
    let mut r = BufReader::new(err);
    let mut seen = String::new();
    loop {
        let mut l = String::new();
        if r.read_line(&mut l).map_err(|e| e.to_string())? == 0 {
            return Err(format!("no {prefix:?} line; stderr was:\n{seen}"));
        }
        if let Some(i) = l.find(prefix) {
            std::thread::spawn(move || {
                let mut sink = String::new();
                let _ = r.read_to_string(&mut sink);
            });
            return Ok(l[i + prefix.len()..].trim().to_string());
        }
        seen.push_str(&l);
    }
}

type Ws = tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// A CDP session on one page.
struct Cdp {
    ws: Ws,
    id: u64,
    session: Option<String>,
}

impl Cdp {
    async fn call(&mut self, method: &str, params: Value) -> Value {
        self.try_call(method, params).await.unwrap_or_else(|v| panic!("CDP {method}: {v}"))
    }

    /// The answer, or the error CDP gave.
    async fn try_call(&mut self, method: &str, params: Value) -> Result<Value, Value> {
        self.id += 1;
        let mut msg = json!({"id": self.id, "method": method, "params": params});
        if let Some(s) = &self.session {
            msg["sessionId"] = json!(s);
        }
        self.ws.send(Message::Text(msg.to_string().into())).await.expect("CDP send");
        loop {
            let m = tokio::time::timeout(Duration::from_secs(20), self.ws.next())
                .await
                .unwrap_or_else(|_| panic!("CDP {method}: no answer in 20 s"));
            let Some(Ok(Message::Text(t))) = m else { panic!("CDP connection ended during {method}") };
            let v: Value = serde_json::from_str(&t).expect("CDP JSON");
            if v["id"] == self.id {
                return match v.get("error") {
                    Some(_) => Err(v),
                    None => Ok(v["result"].clone()),
                };
            }
        }
    }

    async fn eval(&mut self, expr: &str) -> Value {
        let r = self.call("Runtime.evaluate", json!({"expression": expr, "returnByValue": true})).await;
        assert!(r.get("exceptionDetails").is_none(), "{expr}: {r}");
        r["result"]["value"].clone()
    }

    async fn text(&mut self, id: &str) -> String {
        self.eval(&format!("document.getElementById('{id}').textContent"))
            .await
            .as_str()
            .unwrap_or("")
            .to_string()
    }

    async fn number(&mut self, id: &str) -> f64 {
        let t = self.text(id).await;
        t.trim().parse().unwrap_or_else(|_| panic!("#{id} is {t:?}, not a number"))
    }

    async fn wait(&mut self, secs: f64, what: &str, expr: &str) {
        let t0 = Instant::now();
        // False, not an error, while the page is still loading.
        let safe = format!("(() => {{ try {{ return !!({expr}); }} catch (e) {{ return false; }} }})()");
        while t0.elapsed().as_secs_f64() < secs {
            // An evaluation the page's navigation cut short counts as not yet.
            let r =
                self.try_call("Runtime.evaluate", json!({"expression": safe, "returnByValue": true})).await;
            if r.is_ok_and(|r| r["result"]["value"] == json!(true)) {
                return;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        panic!("page: no {what} within {secs} s ({expr})");
    }

    async fn key(&mut self, kind: &str, key: &str, code: u32) {
        let p = json!({"type": kind, "key": key, "code": key, "windowsVirtualKeyCode": code, "nativeVirtualKeyCode": code});
        self.call("Input.dispatchKeyEvent", p).await;
    }

    /// Space pressed and released (as a keyboard sends it: the key with its text).
    async fn space(&mut self) {
        for kind in ["keyDown", "keyUp"] {
            let p = json!({"type": kind, "key": " ", "code": "Space", "text": " ", "windowsVirtualKeyCode": 32, "nativeVirtualKeyCode": 32});
            self.call("Input.dispatchKeyEvent", p).await;
        }
    }

    /// The trolley lever as the cab echoes it, from the page's status.
    async fn trolley_lever(&mut self) -> f64 {
        let t = self.text("levers").await;
        t.split(" / ").nth(1).and_then(|v| v.trim().parse().ok()).unwrap_or_else(|| panic!("levers {t:?}"))
    }

    /// Attaches to a new page at `url`; its session and target.
    async fn open(&mut self, url: &str) -> (String, Value) {
        let keep = self.session.take();
        let target = self.call("Target.createTarget", json!({"url": url})).await;
        let s = self
            .call("Target.attachToTarget", json!({"targetId": target["targetId"], "flatten": true}))
            .await;
        self.session = keep;
        (s["sessionId"].as_str().unwrap().to_string(), target["targetId"].clone())
    }
}

/// Mean, median, 90th and 95th percentile.
fn stats(mut v: Vec<f64>) -> (f64, f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    (v.iter().sum::<f64>() / v.len() as f64, q(0.5), q(0.9), q(0.95))
}

/// One browser test at a time: each measures what a loaded machine lets it.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Starts the headless browser with a profile of its own; it and its DevTools address.
fn start_browser(chrome: &std::path::Path, profile: &std::path::Path) -> (Kill, String) {
    let _ = std::fs::remove_dir_all(profile);
    std::fs::create_dir_all(profile).unwrap();
    let mut c = Command::new(chrome)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--remote-debugging-port=0",
            "--window-size=1400,900",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("about:blank")
        .process_group(0)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{}: {e}", chrome.display()));
    let devtools = line_with(&mut c, "DevTools listening on ").unwrap();
    (Kill(c), devtools)
}

/// The centre's overview from `sitl fleet`: a tile per cab, live at its stream's rate; a
/// tile opens that cab's full station, whose freeze reaches that cab alone (its tile and
/// not the other's shows it frozen). Measures the overview's update interval.
#[test]
fn the_centre_overview_and_one_cab_in_a_real_browser() {
    let Some(chrome) = browser() else {
        assert!(
            std::env::var("HIL_BROWSER_REQUIRED").as_deref() != Ok("1"),
            "HIL_BROWSER_REQUIRED=1 but no chromium-headless-shell"
        );
        eprintln!("SKIP: no chromium-headless-shell");
        return;
    };
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let mut fleet = Command::new(env!("CARGO_BIN_EXE_sitl"))
        .args(["fleet", "--cabs", "2", "--http", "127.0.0.1:0", "--duration", "120", "--zenoh-listen"])
        .arg(format!("tcp/127.0.0.1:{port}"))
        .process_group(0)
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let addr = line_with(&mut fleet, "serving http://").unwrap();
    let _fleet = Kill(fleet);
    let profile = std::env::temp_dir().join(format!("centre-chrome-{}", std::process::id()));
    let (_chrome, devtools) = start_browser(&chrome, &profile);
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async {
        let (ws, _) = tokio_tungstenite::connect_async(devtools.as_str()).await.expect("CDP connect");
        let mut cdp = Cdp { ws, id: 0, session: None };
        let (p, _) = cdp.open(&format!("http://{addr}/")).await;
        cdp.session = Some(p);
        cdp.call("Runtime.enable", json!({})).await;
        let mode = |cab: &str| format!("document.querySelector('#tile-{cab} .mode').textContent");
        cdp.wait(30.0, "two tiles Ready", &format!("{} === 'Ready' && {} === 'Ready'", mode("cab1"), mode("cab2"))).await;
        assert_eq!(cdp.text("count").await, "2");
        tokio::time::sleep(Duration::from_millis(1500)).await;
        let iv: Vec<f64> = serde_json::from_value(cdp.eval("window.centrePerf.intervals").await).unwrap();
        let (_, i50, i90, _) = stats(iv.clone());
        let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
        eprintln!("centre browser: overview update interval median {i50:.1} ms, p90 {i90:.1} over {} updates; load average {}",
            iv.len(), load.split_whitespace().take(3).collect::<Vec<_>>().join(" "));
        // The goal is >= 10 Hz (100 ms); the centre sends every 50 ms.
        assert!(i50 <= 100.0, "overview median update interval {i50:.1} ms");
        let shot = cdp.call("Page.captureScreenshot", json!({"format": "png"})).await;
        let png = base64::engine::general_purpose::STANDARD.decode(shot["data"].as_str().unwrap()).unwrap();
        let out = std::env::var_os("CENTRE_SCREENSHOT")
            .map_or_else(|| PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("centre.png"), PathBuf::from);
        std::fs::write(&out, &png).unwrap();
        eprintln!("centre browser: screenshot {}", out.display());

        // The tile opens cab2's full station; its freeze reaches cab2 alone.
        cdp.eval("setTimeout(() => document.getElementById('tile-cab2').click(), 0)").await;
        cdp.wait(10.0, "cab2's station", "location.pathname === '/cab/cab2/'").await;
        cdp.wait(20.0, "cab2 Ready", "document.getElementById('mode').textContent === 'Ready'").await;
        assert!(cdp.text("cab").await.starts_with("cab cab2"), "{}", cdp.text("cab").await);
        let t1 = cdp.number("time").await;
        tokio::time::sleep(Duration::from_millis(700)).await;
        assert!(cdp.number("time").await > t1 + 0.3, "cab2's time runs");
        cdp.eval("document.getElementById('freeze').click()").await;
        cdp.wait(5.0, "cab2 FROZEN", "document.getElementById('frozen').textContent === 'FROZEN'").await;
        // After this evaluation has answered: a navigation during it cuts it off.
        cdp.eval("setTimeout(() => history.back(), 0)").await;
        cdp.wait(10.0, "the overview again", &format!("{} === 'Ready'", mode("cab1"))).await;
        cdp.wait(5.0, "cab2's tile frozen", "document.querySelector('#tile-cab2 td[data-k=time]').textContent.includes('FROZEN')").await;
        let t = cdp.eval("document.querySelector('#tile-cab1 td[data-k=time]').textContent").await;
        assert!(!t.as_str().unwrap().contains("FROZEN"), "cab1 frozen by cab2's command: {t}");
    });
    let _ = std::fs::remove_dir_all(&profile);
}

#[test]
fn the_station_page_flies_the_crane_in_a_real_browser() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(chrome) = browser() else {
        assert!(
            std::env::var("HIL_BROWSER_REQUIRED").as_deref() != Ok("1"),
            "HIL_BROWSER_REQUIRED=1 but no chromium-headless-shell (apt-get install chromium-headless-shell)"
        );
        eprintln!("SKIP: no chromium-headless-shell; apt-get install chromium-headless-shell (HIL_BROWSER=path to choose one)");
        return;
    };
    let t_start = Instant::now();
    // A library of its own: a real drill, a drill whose name is script, and a scenario that
    // injects a fault at 1 s and clears it at 3 s.
    let lib = std::env::temp_dir().join(format!("station-browser-lib-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&lib);
    for d in ["drills", "scenarios"] {
        std::fs::create_dir_all(lib.join(d)).unwrap();
    }
    let drill =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/drills/stack-top.toml")).unwrap();
    std::fs::write(lib.join("drills/stack-top.toml"), &drill).unwrap();
    let pwn: Vec<String> = drill
        .lines()
        .map(|l| {
            if l.starts_with("name") {
                r#"name = "</script><script>window.PWNED=1</script>""#.into()
            } else {
                l.into()
            }
        })
        .collect();
    std::fs::write(lib.join("drills/pwn.toml"), pwn.join("\n")).unwrap();
    std::fs::write(
        lib.join("scenarios/inject.toml"),
        "max_time = 60.0\n[start]\nx = 20.0\ny = 50.0\nl = 20.0\n\
         [[event]]\nt = 1.0\ninject = [\"wind-sensor\"]\nwind = { mean = 12.0, dir = 0.0 }\n\
         [[event]]\nt = 3.0\ninject = []\n",
    )
    .unwrap();
    let db = lib.join("records.sqlite");
    let mut sitl = Command::new(env!("CARGO_BIN_EXE_sitl"))
        .args(["serve", "--http", "127.0.0.1:0", "--zenoh-listen", "tcp/127.0.0.1:0", "--library"])
        .arg(&lib)
        .arg("--db")
        .arg(&db)
        .process_group(0)
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let addr = line_with(&mut sitl, "serving http://").unwrap();
    let mut sitl = Some(Kill(sitl));

    let profile = std::env::temp_dir().join(format!("station-chrome-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&profile);
    std::fs::create_dir_all(&profile).unwrap();
    let mut c = Command::new(&chrome)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--remote-debugging-port=0",
            "--window-size=1400,900",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("about:blank")
        .process_group(0)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{}: {e}", chrome.display()));
    let devtools = line_with(&mut c, "DevTools listening on ").unwrap();
    let _chrome = Kill(c);

    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async {
        let (ws, _) = tokio_tungstenite::connect_async(devtools.as_str()).await.expect("CDP connect");
        let mut cdp = Cdp { ws, id: 0, session: None };
        let url = format!("http://{addr}/");
        let (p1, _) = cdp.open(&url).await;
        cdp.session = Some(p1.clone());
        cdp.call("Runtime.enable", json!({})).await;
        let metrics = |w: u32, scale: u32| json!({"width": w, "height": 900, "deviceScaleFactor": scale, "mobile": false});
        cdp.call("Emulation.setDeviceMetricsOverride", metrics(1400, 1)).await;

        // Live values change.
        cdp.wait(20.0, "mode Ready", "document.getElementById('mode').textContent === 'Ready'").await;
        let t1 = cdp.number("time").await;
        tokio::time::sleep(Duration::from_millis(700)).await;
        let t2 = cdp.number("time").await;
        assert!(t2 > t1 + 0.3, "time {t1} -> {t2}");
        assert_eq!(cdp.text("link").await, "live");
        assert_eq!(cdp.eval("document.body.classList.contains('stale')").await, json!(false));
        cdp.wait(3.0, "this page drives", "document.getElementById('driver').textContent.startsWith('This page drives')").await;

        // The scene draws the bay: the box to pick at x = 45 m, opaque, in its colour.
        let probe = r#"(() => { const s = window.stationPerf.scene; const b = s.supports.find(b => b.container);
            if (!b) return null; const dpr = window.devicePixelRatio;
            const d = document.getElementById('side').getContext('2d')
              .getImageData(Math.round((b.x + b.w / 2) * dpr), Math.round((b.y + b.h / 2) * dpr), 1, 1).data;
            return { x: s.X0 + (b.x + b.w / 2) / s.k, width: b.w / s.k, pixel: Array.from(d), colour: b.colour,
              boxes: s.supports.filter(b => b.container).length }; })()"#;
        let b = cdp.eval(probe).await;
        assert!((b["x"].as_f64().unwrap() - 45.0).abs() < 0.2 && (b["width"].as_f64().unwrap() - 2.438).abs() < 0.05, "{b}");
        let px: Vec<u8> = serde_json::from_value(b["pixel"].clone()).unwrap();
        let hex = format!("#{:02x}{:02x}{:02x}", px[0], px[1], px[2]);
        assert_eq!((px[3], hex.as_str()), (255, b["colour"].as_str().unwrap()), "the box's pixel: {b}");

        // Keys drive only while the scene has the focus: ↓ in the run list is the list's.
        cdp.wait(3.0, "the run choice", "!document.getElementById('run-choice').hidden").await;
        cdp.eval("document.getElementById('run').focus()").await;
        cdp.key("keyDown", "ArrowDown", 40).await;
        tokio::time::sleep(Duration::from_millis(400)).await;
        cdp.key("keyUp", "ArrowDown", 40).await;
        assert_eq!(cdp.text("levers").await, "0.00 / 0.00 / 0.00", "a key outside the scene moved a lever");
        // (↓ moved the list's choice; back to the run there is.)
        cdp.eval("document.getElementById('run').value = JSON.stringify('default')").await;
        // Space presses a focused button (freeze) instead of zeroing the levers.
        cdp.eval("document.getElementById('freeze').focus()").await;
        cdp.space().await;
        cdp.wait(3.0, "FROZEN by Space", "document.getElementById('frozen').textContent === 'FROZEN'").await;
        cdp.space().await;
        cdp.wait(3.0, "unfrozen by Space", "document.getElementById('frozen').textContent === ''").await;

        // A lever key in the scene moves the trolley (held, the page repeats it), and each
        // press and release is timed by the page from the key event to the first display frame
        // showing the cab's lever echo moved (the whole way: page, WebSocket, station, emulated
        // cab, Controller, bus, mirror, WebSocket, display).
        cdp.eval("document.getElementById('scene').focus()").await;
        let x0 = cdp.number("trolley").await;
        cdp.key("keyDown", "ArrowRight", 39).await;
        tokio::time::sleep(Duration::from_millis(2500)).await;
        cdp.key("keyUp", "ArrowRight", 39).await;
        cdp.wait(5.0, "trolley moved", &format!("+document.getElementById('trolley').textContent > {x0} + 0.3"))
            .await;
        for k in 0..8 {
            let (key, code) = if k % 2 == 0 { ("ArrowLeft", 37) } else { ("ArrowRight", 39) };
            tokio::time::sleep(Duration::from_millis(400)).await;
            cdp.key("keyDown", key, code).await;
            tokio::time::sleep(Duration::from_millis(300)).await;
            cdp.key("keyUp", key, code).await;
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
        let lat: Vec<f64> = serde_json::from_value(cdp.eval("window.stationPerf.latencies").await).unwrap();
        let arr: Vec<f64> = serde_json::from_value(cdp.eval("window.stationPerf.arrivals").await).unwrap();
        let inp: Vec<f64> = serde_json::from_value(cdp.eval("window.stationPerf.inputs").await).unwrap();
        assert!(lat.len() >= 8, "lever-to-state latencies measured: {lat:?}");

        // Freeze freezes the model: positions and swing stand still.
        cdp.eval("document.getElementById('freeze').click()").await;
        cdp.wait(3.0, "FROZEN", "document.getElementById('frozen').textContent === 'FROZEN'").await;
        let probe = "['trolley','rope','swing'].map(i => document.getElementById(i).textContent).join(' ')";
        let a = cdp.eval(probe).await;
        tokio::time::sleep(Duration::from_millis(700)).await;
        let b = cdp.eval(probe).await;
        assert_eq!(a, b, "frozen");
        cdp.eval("document.getElementById('freeze').click()").await;
        cdp.wait(3.0, "unfrozen", "document.getElementById('frozen').textContent === ''").await;

        // Frame interval while rendering, over the last 600 display frames.
        let iv: Vec<f64> = serde_json::from_value(cdp.eval("window.stationPerf.intervals").await).unwrap();
        assert!(iv.len() >= 100, "{} frames", iv.len());
        let (fm, f50, _, f95) = stats(iv.clone());
        let (lm, l50, l90, l95) = stats(lat.clone());
        let (_, a50, a90, _) = stats(arr.clone());
        let (_, i50, i90, _) = stats(inp.clone());
        let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
        eprintln!(
            "station browser: frame interval mean {fm:.1} ms, median {f50:.1}, p95 {f95:.1} over {} frames; \
             lever key to the frame showing it: mean {lm:.1} ms, median {l50:.1}, p90 {l90:.1}, p95 {l95:.1} \
             over {} key events (to its handler: median {i50:.1}, p90 {i90:.1}; to the state's arrival: median \
             {a50:.1}, p90 {a90:.1}); load average {}",
            iv.len(),
            lat.len(),
            load.split_whitespace().take(3).collect::<Vec<_>>().join(" ")
        );
        // The goals (20 ms, 50 ms) are figures for docs/PERFORMANCE.md, not asserted: on a
        // loaded shared machine both double. Asserted: it renders continuously and answers.
        assert!(f50 <= 100.0, "median frame interval {f50:.1} ms");
        assert!(l50 <= 500.0, "median lever latency {l50:.1} ms");

        let shot = cdp.call("Page.captureScreenshot", json!({"format": "png"})).await;
        let png = base64::engine::general_purpose::STANDARD.decode(shot["data"].as_str().unwrap()).unwrap();
        assert!(png.starts_with(b"\x89PNG"), "a PNG");
        let out = std::env::var_os("STATION_SCREENSHOT")
            .map_or_else(|| PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("station.png"), PathBuf::from);
        std::fs::write(&out, &png).unwrap();
        eprintln!("station browser: screenshot {}", out.display());

        // A second page is view-only: it says so, and its keys never move the lever the first
        // page holds.
        let (p2, p2_target) = cdp.open(&url).await;
        cdp.session = Some(p2.clone());
        cdp.wait(10.0, "page 2 view-only", "document.getElementById('driver').textContent.startsWith('View only: page')").await;
        assert_eq!(cdp.eval("document.getElementById('take').hidden").await, json!(false), "it may take them over");
        cdp.session = Some(p1.clone());
        cdp.eval("document.getElementById('scene').focus()").await;
        cdp.key("keyDown", "ArrowRight", 39).await;
        cdp.wait(3.0, "page 1's lever", "+document.getElementById('levers').textContent.split(' / ')[1] > 0.2").await;
        cdp.session = Some(p2.clone());
        cdp.eval("document.getElementById('scene').focus()").await;
        cdp.key("keyDown", "ArrowLeft", 37).await;
        for _ in 0..6 {
            tokio::time::sleep(Duration::from_millis(100)).await;
            let v = cdp.trolley_lever().await;
            assert!(v > 0.2, "page 2 moved the lever page 1 holds: {v}");
        }
        cdp.key("keyUp", "ArrowLeft", 37).await;
        cdp.session = Some(p1.clone());
        cdp.key("keyUp", "ArrowRight", 39).await;
        cdp.session = None;
        cdp.call("Target.closeTarget", json!({"targetId": p2_target})).await;
        cdp.session = Some(p1.clone());
        cdp.wait(3.0, "the lever back at zero", "document.getElementById('levers').textContent === '0.00 / 0.00 / 0.00'").await;

        // A fault button lights when its injection is on the bus, and clear faults + reset
        // after an e-stop ends in Ready, the button dark again.
        cdp.eval("document.getElementById('inject-estop').click()").await;
        cdp.wait(3.0, "the estop fault", "document.getElementById('faults').textContent.includes('estop')").await;
        cdp.wait(3.0, "the estop button lit", "document.getElementById('inject-estop').className === 'on'").await;
        assert_eq!(cdp.text("s-mode").await, "EStop");
        cdp.eval("document.getElementById('clear').click()").await;
        cdp.wait(8.0, "Ready after clear + reset", "document.getElementById('msg').textContent === 'Ready'").await;
        // The reply can reach the page before the state push that carries the mode.
        cdp.wait(1.0, "the mode shown Ready", "document.getElementById('s-mode').textContent === 'Ready'").await;
        assert_eq!(cdp.eval("document.getElementById('inject-estop').className").await, json!(""));

        // A scenario's injection lights its button, its clearing puts it out; its wind shows.
        let pick = |name: &str| {
            format!(
                r#"(() => {{ const s = document.getElementById('run');
                const o = [...s.options].find(o => o.textContent === '{name}');
                if (!o) return false; s.value = o.value; document.getElementById('start-run').click(); return true; }})()"#
            )
        };
        assert_eq!(cdp.eval(&pick("inject.toml")).await, json!(true), "inject.toml among the scenarios");
        cdp.wait(5.0, "the scenario's title", "document.getElementById('cab').textContent.includes('inject.toml')").await;
        cdp.wait(5.0, "the scenario's injection lit", "document.getElementById('inject-wind-sensor').className === 'on'").await;
        assert!(cdp.text("wind-now").await.contains("12.0 m/s"), "the scenario's wind");
        cdp.wait(5.0, "its clearing", "document.getElementById('inject-wind-sensor').className === ''").await;
        assert_eq!(cdp.eval("JSON.parse(document.getElementById('run').value)").await, json!({"scenario": "inject.toml"}), "the run list follows the run");

        // A drill whose name is script: shown as text, never run.
        assert_eq!(cdp.eval(&pick("pwn.toml")).await, json!(true));
        cdp.wait(5.0, "the drill's title", "document.getElementById('cab').textContent.includes('pwn.toml')").await;
        assert!(cdp.text("cab").await.contains("</script><script>window.PWNED=1</script>"));
        assert_eq!(cdp.eval("typeof window.PWNED").await, json!("undefined"), "the drill's name ran as script");

        // The run choice restarts the cab with a drill: its start, its stacks drawn.
        assert_eq!(cdp.eval(&pick("stack-top.toml")).await, json!(true), "stack-top.toml among the drills");
        cdp.wait(5.0, "the drill's title", "document.getElementById('cab').textContent.includes('stack-top.toml')").await;
        cdp.wait(5.0, "the drill's start", "document.getElementById('trolley').textContent === '34.00'").await;
        assert_eq!(cdp.text("faults").await, "none", "a fresh cab: the estop was the old run's");
        // Its quay and three stacks, and the box it starts with on the spreader.
        let scene = cdp.eval("[window.stationPerf.scene.supports.length, window.stationPerf.scene.carried]").await;
        assert_eq!(scene, json!([4, true]), "the drill's stacks and carried box drawn");

        // A trainee signed in from the page's field is recorded while the cab runs; the end
        // of the session is the page's button too. The live page has no replay bar.
        assert_eq!(cdp.eval("getComputedStyle(document.getElementById('replay-bar')).display").await, json!("none"));
        cdp.eval("document.getElementById('trainee').value = 'Ana <i>x'; document.getElementById('signin').requestSubmit()").await;
        cdp.wait(10.0, "the trainee recorded", "document.getElementById('session').textContent.startsWith('signed in: Ana <i>x (recording')").await;
        tokio::time::sleep(Duration::from_millis(1500)).await;
        cdp.eval("document.getElementById('end-session').click()").await;
        cdp.wait(5.0, "the session ended", "document.getElementById('session').textContent.startsWith('no trainee signed in')").await;

        // That session replayed from its bus log: marked, the same scene and stream, the
        // instructor's controls gone, the timeline paused and sped up from the page.
        let (p3, p3_target) = cdp.open(&format!("http://{addr}/replay?session=1")).await;
        cdp.session = Some(p3.clone());
        cdp.call("Runtime.enable", json!({})).await;
        cdp.wait(10.0, "the replay bar", "!document.getElementById('replay-bar').hidden && document.body.classList.contains('replay')").await;
        cdp.wait(10.0, "replayed states", "window.stationPerf.states > 20 && document.getElementById('mode').textContent !== '–'").await;
        assert!(cdp.text("cab").await.contains("replay of session 1: Ana <i>x, drill stack top"), "{}", cdp.text("cab").await);
        assert_eq!(cdp.eval("getComputedStyle(document.getElementById('instructor-panel')).display").await, json!("none"));
        assert_eq!(cdp.eval("[window.stationPerf.scene.supports.length, window.stationPerf.scene.carried]").await, json!([4, true]), "the drill's bay drawn");
        cdp.wait(3.0, "the timeline playing", "window.stationPerf.timeline && window.stationPerf.timeline.playing").await;
        cdp.eval("document.getElementById('r-pause').click()").await;
        cdp.wait(3.0, "the timeline paused", "window.stationPerf.timeline.playing === false").await;
        let t1 = cdp.number("time").await;
        tokio::time::sleep(Duration::from_millis(500)).await;
        assert_eq!(cdp.number("time").await, t1, "paused: the replay stands still");
        cdp.eval("const s = document.getElementById('r-speed'); s.value = '4'; s.dispatchEvent(new Event('change'))").await;
        cdp.eval("document.getElementById('r-play').click()").await;
        cdp.wait(3.0, "4x", "window.stationPerf.timeline.speed === 4 && window.stationPerf.timeline.playing").await;
        let shot = cdp.call("Page.captureScreenshot", json!({"format": "png"})).await;
        let png = base64::engine::general_purpose::STANDARD.decode(shot["data"].as_str().unwrap()).unwrap();
        let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("station-replay.png");
        std::fs::write(&out, png).unwrap();
        eprintln!("station browser: replay screenshot {}", out.display());
        cdp.session = None;
        cdp.call("Target.closeTarget", json!({"targetId": p3_target})).await;
        cdp.session = Some(p1.clone());

        // At 1024 px everything is on the screen; at twice the pixel density the canvases
        // have twice the pixels.
        cdp.call("Emulation.setDeviceMetricsOverride", metrics(1024, 2)).await;
        tokio::time::sleep(Duration::from_millis(500)).await;
        let fit = cdp
            .eval("[document.documentElement.scrollWidth, document.getElementById('side-panels').getBoundingClientRect().right, \
                   document.getElementById('side').width, document.getElementById('side').clientWidth]")
            .await;
        let f: Vec<f64> = serde_json::from_value(fit).unwrap();
        assert!(f[0] <= 1024.0 && f[1] <= 1024.0, "cut off at 1024 px: {f:?}");
        assert_eq!(f[2], 2.0 * f[3], "the scene at the screen's pixel density: {f:?}");

        // The stream lost: the page greys and says so.
        drop(sitl.take());
        cdp.wait(5.0, "the page greyed", "document.body.classList.contains('stale')").await;
        assert!(cdp.text("link").await.contains("lost"));
    });
    let _ = std::fs::remove_dir_all(&profile);
    let _ = std::fs::remove_dir_all(&lib);
    assert!(t_start.elapsed() < Duration::from_secs(120), "took {:?}", t_start.elapsed());
}
