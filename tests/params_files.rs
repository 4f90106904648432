//! `ParamsFile` pointing at something that is not a small regular file: a character device, a
//! FIFO with no writer, a directory, an oversized file, an unreadable file, a binary file, a file
//! with a very long broken line. Each must return fmi2Error at once with one message naming the
//! path and the reason, change nothing, and leave the instance usable. A watchdog fails the test
//! instead of hanging when a case blocks.

mod common;

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

use common::{instance, Msg, Steps};
use ev_propulsion::fmi2::types::*;

fn tmp_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("evp-params-files-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn errors(m: &[Msg]) -> Vec<String> {
    m.iter().filter(|m| m.status == FMI2_ERROR).map(|m| m.text.clone()).collect()
}

/// Sets `ParamsFile = path` on a fresh instance that has `rwd.toml` applied, in a thread with a
/// 10 s watchdog. Asserts fmi2Error, exactly one error message containing the path and `reason`,
/// nothing changed (still `rwd.toml`: no front motor), and that the instance then initializes and
/// drives.
fn refused(path: &Path, reason: &str) -> String {
    let (tx, rx) = mpsc::channel();
    let p = path.to_str().unwrap().to_owned();
    std::thread::spawn(move || {
        let f = instance("params_files");
        assert_eq!(f.set_string(&["ParamsFile"], &["rwd.toml"]), FMI2_OK, "{:?}", f.messages());
        f.messages();
        let s = f.set_string(&["ParamsFile"], &[&p]);
        let msgs = f.messages();
        f.setup_and_enter(None);
        let after = (f.get_string("ParamsFile"), f.get_integer(&["PTparams.FrontAxle.N_motor"])[0]);
        f.exit_init();
        f.set_real(&["Driver.GasPedal", "Vehicle.vx"], &[0.5, 10.0]);
        let mut ok = true;
        for k in 0..100 {
            ok &= f.do_step(k as f64 * 1e-3, 1e-3) == FMI2_OK;
        }
        let trq = f.get_real(&["PT.WRL.Trq_Drive"])[0];
        tx.send((s, msgs, after, ok, trq)).unwrap();
    });
    let (s, msgs, (file_after, front_after), ok, trq) = match rx.recv_timeout(Duration::from_secs(10)) {
        Ok(r) => r,
        Err(mpsc::RecvTimeoutError::Timeout) => panic!("ParamsFile = {path:?} did not return in 10 s"),
        Err(mpsc::RecvTimeoutError::Disconnected) => panic!("ParamsFile = {path:?}: the host thread failed (above)"),
    };
    assert_eq!(s, FMI2_ERROR, "ParamsFile = {path:?}: {msgs:?}");
    let e = errors(&msgs);
    assert_eq!(e.len(), 1, "one error message: {msgs:?}");
    assert!(e[0].starts_with("ParamsFile: "), "{}", e[0]);
    assert!(e[0].contains(path.to_str().unwrap()), "names the path: {}", e[0]);
    assert!(e[0].contains(reason), "says {reason:?}: {}", e[0]);
    assert!(e[0].len() < 600, "bounded message: {} bytes", e[0].len());
    assert_eq!(file_after, "rwd.toml", "ParamsFile unchanged");
    assert_eq!(front_after, 0, "parameters unchanged (rwd.toml has no front motor)");
    assert!(ok && trq > 10.0, "instance still works: ok={ok} trq={trq}");
    e[0].clone()
}

#[cfg(unix)]
#[test]
fn a_character_device_is_refused_without_reading() {
    refused(Path::new("/dev/zero"), "is a character device, not a regular file");
    refused(Path::new("/dev/null"), "is a character device, not a regular file");
}

#[cfg(unix)]
#[test]
fn a_fifo_with_no_writer_is_refused_without_blocking() {
    let p = tmp_dir().join("fifo.toml");
    let _ = std::fs::remove_file(&p);
    let st = std::process::Command::new("mkfifo").arg(&p).status().expect("mkfifo");
    assert!(st.success());
    refused(&p, "is a FIFO (named pipe), not a regular file");
    std::fs::remove_file(&p).unwrap();
}

#[test]
fn a_directory_is_refused() {
    let d = tmp_dir().join("dir.toml");
    std::fs::create_dir_all(&d).unwrap();
    refused(&d, "is a directory, not a regular file");
}

#[test]
fn a_file_over_one_mebibyte_is_refused_before_reading() {
    let p = tmp_dir().join("big.toml");
    let mut text = String::from("[PTparams.FrontAxle]\nN_motor = 2\n");
    while text.len() <= 3 << 20 {
        text.push_str("# padding padding padding padding padding padding padding padding padding\n");
    }
    std::fs::write(&p, &text).unwrap();
    let e = refused(&p, "is larger than the limit of 1048576 bytes (1 MiB)");
    assert!(e.contains(&format!("{} bytes", text.len())), "{e}");
    std::fs::remove_file(&p).unwrap();
}

#[test]
fn an_unreadable_file_is_refused() {
    let p = tmp_dir().join("unreadable.toml");
    std::fs::write(&p, "[PTparams.FrontAxle]\nN_motor = 2\n").unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o000)).unwrap();
    }
    if std::fs::File::open(&p).is_err() {
        refused(&p, "cannot read: Permission denied");
    } else {
        // Running as root: permissions do not stop reading. /proc/self/mem is a file whose read
        // at offset 0 fails (EIO), an unreadable file for root too.
        #[cfg(target_os = "linux")]
        refused(Path::new("/proc/self/mem"), "cannot read: ");
    }
    std::fs::remove_file(&p).unwrap();
}

#[test]
fn a_binary_file_is_refused_as_not_text() {
    let p = tmp_dir().join("binary.toml");
    std::fs::write(&p, b"N_motor = \xff\xfe\x00\x01").unwrap();
    refused(&p, "is not UTF-8 text (invalid byte at offset 10)");
    std::fs::remove_file(&p).unwrap();
}

#[test]
fn a_syntax_error_quotes_one_line_cut_to_about_200_characters() {
    let p = tmp_dir().join("broken.toml");
    let text = format!("[PTparams.FrontAxle]\nN_motor = 2 {}\nnext = 1\n", "y".repeat(50_000));
    std::fs::write(&p, &text).unwrap();
    let e = refused(&p, "not valid TOML at line 2, column ");
    let quote = e.rsplit_once(": `").unwrap().1;
    assert!(quote.starts_with("N_motor = 2 yyy") && quote.ends_with("…`"), "{quote}");
    assert!(quote.chars().count() <= 202 && !e.contains("next"), "{e}");
    std::fs::remove_file(&p).unwrap();
}

#[test]
fn a_valid_absolute_file_is_applied() {
    let p = tmp_dir().join("valid.toml");
    std::fs::write(&p, "[PTparams.FrontAxle]\nN_motor = 2\n[PTparams.RearAxle]\nN_motor = 2\n").unwrap();
    let f = instance("params_files_valid");
    assert_eq!(f.set_string(&["ParamsFile"], &[p.to_str().unwrap()]), FMI2_OK, "{:?}", f.messages());
    f.setup_and_enter(None);
    assert_eq!(f.get_integer(&["PTparams.FrontAxle.N_motor", "PTparams.RearAxle.N_motor"]), vec![2, 2]);
    assert_eq!(f.get_string("ParamsFile"), p.to_str().unwrap());
    f.exit_init();
    f.set_real(&["Driver.GasPedal", "Vehicle.vx"], &[0.5, 10.0]);
    for k in 0..100 {
        assert_eq!(f.do_step(k as f64 * 1e-3, 1e-3), FMI2_OK);
    }
    let t = f.get_real(&["PT.WFL.Trq_Drive", "PT.WRL.Trq_Drive"]);
    assert!(t[0] > 10.0 && t[1] > 10.0, "{t:?}");
    std::fs::remove_file(&p).unwrap();
}
