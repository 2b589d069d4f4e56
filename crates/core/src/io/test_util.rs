//! Helpers of the unit tests of the file formats.

use crate::error::Result;
use std::fmt::Debug;
use std::path::{Path, PathBuf};

/// Write `contents` to `dir/name` and return the path.
pub(crate) fn write(dir: &Path, name: &str, contents: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, contents).unwrap();
    p
}

/// Assert that `r` failed with a message containing every one of `needles`.
#[track_caller]
pub(crate) fn assert_err<T: Debug>(r: Result<T>, needles: &[&str]) {
    match r {
        Ok(v) => panic!("expected an error containing {needles:?}, got Ok({v:?})"),
        Err(e) => {
            let msg = e.to_string();
            for n in needles {
                assert!(
                    msg.contains(n),
                    "error message {msg:?} does not contain {n:?}"
                );
            }
        }
    }
}
