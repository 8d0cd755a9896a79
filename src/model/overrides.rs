//! A one-line change of a PFC's mode, as the command line's `--pfc ID=...` gives it.

use std::fmt;
use std::str::FromStr;

use crate::error::num;

/// A new setting for one PFC, as given by `--pfc ID=...`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PfcSetting {
    /// `ID=blocked`.
    Blocked,
    /// `ID=n_h:VALUE`.
    FixedNh(f64),
    /// `ID=p_pu:VALUE`.
    TargetPu(f64),
    /// `ID=p_mw:VALUE`.
    TargetMw(f64),
    /// `ID=i_ka:VALUE`: current mode with a target per circuit, kA (the current through the
    /// PFC's line into its `at` bus, as the case file's `i_target_ka`).
    CurrentKa(f64),
}

/// An override of one PFC's mode: `ID=blocked`, `ID=n_h:VALUE`, `ID=p_pu:VALUE`, `ID=p_mw:VALUE`
/// or `ID=i_ka:VALUE`.
///
/// ```
/// use hvdcflow::{PfcOverride, PfcSetting};
/// let ov: PfcOverride = "SPDC-1=p_pu:0.4".parse().unwrap();
/// assert_eq!(ov.id, "SPDC-1");
/// assert_eq!(ov.setting, PfcSetting::TargetPu(0.4));
/// let current: PfcOverride = "SPDC-1=i_ka:0.3".parse().unwrap();
/// assert_eq!(current.setting, PfcSetting::CurrentKa(0.3));
/// assert!("SPDC-1=fast".parse::<PfcOverride>().is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct PfcOverride {
    /// PFC id.
    pub id: String,
    /// The new setting.
    pub setting: PfcSetting,
}

impl FromStr for PfcOverride {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        const FORMS: &str =
            "expected ID=blocked, ID=n_h:VALUE, ID=p_pu:VALUE, ID=p_mw:VALUE or ID=i_ka:VALUE";
        // The argument is echoed escaped, so that the message stays one line.
        let shown = crate::error::esc(s);
        let (id, rest) = s.rsplit_once('=').ok_or_else(|| format!("`{shown}`: {FORMS}"))?;
        if id.trim().is_empty() {
            return Err(format!("`{shown}`: empty PFC id; {FORMS}"));
        }
        let setting = if rest == "blocked" {
            PfcSetting::Blocked
        } else {
            let (key, val) = rest
                .split_once(':')
                .ok_or_else(|| format!("`{shown}`: {FORMS}"))?;
            let x: f64 =
                val.parse().ok().filter(|x: &f64| x.is_finite()).ok_or_else(|| {
                    format!("`{shown}`: `{}` is not a finite number", crate::error::esc(val))
                })?;
            match key {
                "n_h" => PfcSetting::FixedNh(x),
                "p_pu" => PfcSetting::TargetPu(x),
                "p_mw" => PfcSetting::TargetMw(x),
                "i_ka" => PfcSetting::CurrentKa(x),
                _ => {
                    return Err(format!(
                        "`{shown}`: unknown setting `{}`; {FORMS}",
                        crate::error::esc(key)
                    ))
                }
            }
        };
        Ok(PfcOverride {
            id: id.to_string(),
            setting,
        })
    }
}

impl fmt::Display for PfcOverride {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.setting {
            PfcSetting::Blocked => write!(f, "{}=blocked", self.id),
            PfcSetting::FixedNh(x) => write!(f, "{}=n_h:{}", self.id, num(x)),
            PfcSetting::TargetPu(x) => write!(f, "{}=p_pu:{}", self.id, num(x)),
            PfcSetting::TargetMw(x) => write!(f, "{}=p_mw:{}", self.id, num(x)),
            PfcSetting::CurrentKa(x) => write!(f, "{}=i_ka:{}", self.id, num(x)),
        }
    }
}
