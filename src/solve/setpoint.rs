//! [`SetPoint`]: a change of one set-point in engineering units, applied to a prepared
//! [`Problem`] in one place ([`Problem::apply`]) — the time series, the sweep and any caller that
//! drives a problem through many operating points use it instead of converting units themselves.
//!
//! A set-point keeps the problem's structure (its pattern and the workspace's symbolic analysis):
//! it changes a value, not a bus type or a converter mode. An element out of service in the
//! problem ignores its set-points. Taking an element in or out of service changes the structure:
//! that is an edit of the [`crate::Grid`] ([`crate::Grid::edit`]) and a new problem.

use crate::model::ids::{BusIx, DcdcIx, PfcIx};
use crate::network::{PuBus, PuDcdcControl, PuPfcControl};
use crate::solve::problem::{Problem, SetPointError};
use crate::units::{MAX_P_PU, MAX_V_PU, MIN_V_PU};

/// A power given in MW or in per unit of the grid's power base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Power {
    /// MW.
    Mw(f64),
    /// pu of `base_power_mw`.
    Pu(f64),
}

/// One set-point, in engineering units, of one element by typed index.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum SetPoint {
    /// A P bus's injection into the grid (`p_mw` / `p_pu`).
    BusP {
        /// The bus.
        bus: BusIx,
        /// The injection.
        p: Power,
    },
    /// A slack bus's voltage (`v_pu`).
    SlackV {
        /// The bus.
        bus: BusIx,
        /// Voltage, pu.
        v_pu: f64,
    },
    /// A droop bus's power set-point (`p_set_mw` / `p_set_pu`).
    DroopP {
        /// The bus.
        bus: BusIx,
        /// `P_set`.
        p: Power,
    },
    /// A droop bus's voltage set-point (`v_set_pu`).
    DroopV {
        /// The bus.
        bus: BusIx,
        /// `V_set`, pu.
        v_pu: f64,
    },
    /// A PFC's power target in power mode (`p_target_mw` / `p_target_pu`).
    PfcTarget {
        /// The PFC.
        pfc: PfcIx,
        /// Power out of the controlled line into its `at` end.
        p: Power,
    },
    /// A PFC's current target in current mode (`i_target_ka`, per circuit).
    PfcCurrent {
        /// The PFC.
        pfc: PfcIx,
        /// Current per circuit out of the controlled line into its `at` end, kA.
        i_ka: f64,
    },
    /// A PFC's ratio in fixed mode (`n_h`).
    PfcRatio {
        /// The PFC.
        pfc: PfcIx,
        /// `n_H`.
        n_h: f64,
    },
    /// A DC/DC converter's power set-point in power mode (`p_mw` / `p_pu`, input → output).
    DcdcPower {
        /// The DC/DC converter.
        dcdc: DcdcIx,
        /// Power through the device, input → output.
        p: Power,
    },
}

impl Problem {
    /// Applies one set-point: converts it to per unit on the network's bases and sets it,
    /// checking it against the case file's bounds (powers at most 1e6 pu, voltages within
    /// 0.01..=10 pu, `n_h_min ≤ n_H ≤ n_h_max` and `1 + n_H > 0`). A set-point of an element out of service
    /// is ignored. Errors when the element is not of the kind or mode the set-point needs.
    ///
    /// ```
    /// use hvdcflow::solve::{Power, SetPoint};
    /// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3")?;
    /// let mut problem = hvdcflow::Problem::from_network(hvdcflow::Network::from_grid(&grid));
    /// let pfc = grid.pfc_index("SPDC-1").unwrap();
    /// problem.apply(&SetPoint::PfcTarget { pfc, p: Power::Pu(0.4) })?;
    /// let out = problem.solve(&hvdcflow::SolveOptions::default());
    /// assert!((out.n_h[pfc.0] - (-0.000447)).abs() < 1e-6);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn apply(&mut self, sp: &SetPoint) -> Result<(), SetPointError> {
        let bases = self.net.bases;
        let pu = |p: Power| match p {
            Power::Mw(x) => bases.p_to_pu(x),
            Power::Pu(x) => x,
        };
        let power = |field: &'static str, p: Power| {
            let x = pu(p);
            if x.is_finite() && x.abs() <= MAX_P_PU {
                Ok(x)
            } else {
                Err(SetPointError::BadValue {
                    field,
                    value: match p {
                        Power::Mw(v) | Power::Pu(v) => v,
                    },
                })
            }
        };
        let voltage = |field: &'static str, v: f64| {
            if (MIN_V_PU..=MAX_V_PU).contains(&v) {
                Ok(v)
            } else {
                Err(SetPointError::BadValue { field, value: v })
            }
        };
        let bus = match *sp {
            SetPoint::BusP { bus, .. }
            | SetPoint::SlackV { bus, .. }
            | SetPoint::DroopP { bus, .. }
            | SetPoint::DroopV { bus, .. } => Some(bus),
            _ => None,
        };
        if let Some(b) = bus {
            match self.net.bus_on.get(b.0) {
                None => return Err(SetPointError::OutOfRange),
                Some(false) => return Ok(()),
                Some(true) => {}
            }
        }
        match *sp {
            SetPoint::BusP { bus, p } => {
                let p_pu = power("p_mw", p)?;
                self.set_bus(bus, PuBus::P { p_pu })
            }
            SetPoint::SlackV { bus, v_pu } => {
                let v_pu = voltage("v_pu", v_pu)?;
                self.set_bus(bus, PuBus::Slack { v_pu })
            }
            SetPoint::DroopP { bus, p } => {
                let p_set = power("p_set_mw", p)?;
                match self.net.buses[bus.0] {
                    PuBus::Droop {
                        v_set_pu,
                        k_pu,
                        deadband_pu,
                        ..
                    } => self.set_bus(
                        bus,
                        PuBus::Droop {
                            v_set_pu,
                            p_set_pu: p_set,
                            k_pu,
                            deadband_pu,
                        },
                    ),
                    _ => Err(SetPointError::BusKind { bus }),
                }
            }
            SetPoint::DroopV { bus, v_pu } => {
                let v_set = voltage("v_set_pu", v_pu)?;
                match self.net.buses[bus.0] {
                    PuBus::Droop {
                        p_set_pu,
                        k_pu,
                        deadband_pu,
                        ..
                    } => self.set_bus(
                        bus,
                        PuBus::Droop {
                            v_set_pu: v_set,
                            p_set_pu,
                            k_pu,
                            deadband_pu,
                        },
                    ),
                    _ => Err(SetPointError::BusKind { bus }),
                }
            }
            SetPoint::PfcTarget { pfc, p } => match self.net.pfcs.get(pfc.0).map(|x| x.control) {
                Some(PuPfcControl::Out) => Ok(()),
                Some(_) => {
                    let target = power("p_target_mw", p)?;
                    match self.net.pfcs[pfc.0].control {
                        PuPfcControl::Power { .. } => self.set_pfc_target(pfc, target),
                        _ => Err(SetPointError::PfcMode { pfc }),
                    }
                }
                None => Err(SetPointError::OutOfRange),
            },
            SetPoint::PfcCurrent { pfc, i_ka } => match self.net.pfcs.get(pfc.0).map(|x| x.control) {
                Some(PuPfcControl::Out) => Ok(()),
                Some(_) if !(i_ka.is_finite() && i_ka.abs() <= 1e6) => Err(SetPointError::BadValue {
                    field: "i_target_ka",
                    value: i_ka,
                }),
                Some(_) => self.set_pfc_current_ka(pfc, i_ka),
                None => Err(SetPointError::OutOfRange),
            },
            SetPoint::PfcRatio { pfc, n_h } => match self.net.pfcs.get(pfc.0) {
                Some(p) if p.control == PuPfcControl::Out => Ok(()),
                Some(p) if !(n_h.is_finite() && n_h > -1.0 && n_h >= p.n_h_min && n_h <= p.n_h_max) => {
                    Err(SetPointError::BadValue {
                        field: "n_h",
                        value: n_h,
                    })
                }
                Some(_) => self.set_pfc_ratio(pfc, n_h),
                None => Err(SetPointError::OutOfRange),
            },
            SetPoint::DcdcPower { dcdc, p } => match self.net.dcdcs.get(dcdc.0).map(|d| d.control) {
                Some(PuDcdcControl::Out) => Ok(()),
                Some(_) => {
                    let target = power("p_mw", p)?;
                    let mw = match p {
                        Power::Mw(x) => x,
                        Power::Pu(x) => bases.p_to_mw(x),
                    };
                    self.set_dcdc_target(dcdc, target, mw)
                }
                None => Err(SetPointError::OutOfRange),
            },
        }
    }
}
