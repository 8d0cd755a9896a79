//! Temporary files and directories: case files, profiles, `-o` and `--output-dir` targets.

use std::ffi::OsStr;
use std::ops::Deref;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Makes every path unique within the test process (the modules of one test binary share it).
static NEXT: AtomicUsize = AtomicUsize::new(0);

/// A path in the temp directory, unique to this process and this value, ending in `-{name}`;
/// removed (file or directory) when dropped, also when the test fails.
pub struct Temp(pub PathBuf);

impl Temp {
    /// The path only: nothing is created there.
    pub fn new(name: &str) -> Temp {
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let p = std::env::temp_dir().join(format!("hvdcflow-test-{}-{n}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        let _ = std::fs::remove_file(&p);
        Temp(p)
    }

    /// A file holding `contents`.
    pub fn with(name: &str, contents: impl AsRef<[u8]>) -> Temp {
        let t = Temp::new(name);
        std::fs::write(&t.0, contents).expect("write temp file");
        t
    }

    /// The path as a string for the command line.
    pub fn path(&self) -> &str {
        self.0.to_str().expect("temp path is UTF-8")
    }
}

impl Deref for Temp {
    type Target = Path;

    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Temp {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<OsStr> for Temp {
    fn as_ref(&self) -> &OsStr {
        self.0.as_os_str()
    }
}

impl Drop for Temp {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
        let _ = std::fs::remove_file(&self.0);
    }
}

/// A case file `{name}.toml` holding `contents`.
pub fn case_file(name: &str, contents: impl AsRef<[u8]>) -> Temp {
    Temp::with(&format!("{name}.toml"), contents)
}
