//! A line outage applied in place (`Grid::check_line_out`, `Network::set_line`,
//! `Problem::set_line`, `Prepared::take_line_out`): validation gives the answer it gives the case
//! with the line out, the network and the problem are the ones built from that case, bit for bit,
//! and so is every solve and its flows; putting the line back gives the case's own again.

use hvdcflow::network::PuLine;
use hvdcflow::{generate, GenerateOptions, Grid, LineIx, Network, Prepared, Problem, SolveOptions};

use crate::common::{b4_with_pfc, dcs3, path};

/// Shipped and generated cases with PFCs, DC/DC converters, islands and radial buses.
fn cases() -> Vec<Grid> {
    vec![
        dcs3(),
        hvdcflow::load_case(path("data/cigre_b4.toml")).unwrap(),
        b4_with_pfc(),
        // Outages that split an island with a slack on each side, leave a bus without one, and
        // take out a PFC's controlled line.
        generate(&GenerateOptions::new(60, 3).with_pfcs(2)).unwrap(),
        // No converter controls: the outages of lines that are not bridges skip the topology
        // checks (`Prepared::take_line_out`'s shortcut), the bridges do not.
        generate(&GenerateOptions::new(60, 3)).unwrap(),
        dcs3()
            .edit(|g| g.pfcs[0].mode = hvdcflow::PfcMode::Blocked)
            .unwrap(),
    ]
}

fn without(grid: &Grid, l: LineIx) -> Result<Grid, hvdcflow::ValidationError> {
    grid.edit(|g| g.lines[l.0].in_service = false)
}

#[test]
fn check_line_out_is_the_validation_of_the_case_with_the_line_out() {
    let (mut ok, mut err) = (0, 0);
    for grid in cases() {
        for l in grid.line_ixs() {
            let expected = without(&grid, l).map(|_| ());
            assert_eq!(
                grid.check_line_out(l),
                expected,
                "{} {}",
                grid.name(),
                grid.line(l).id
            );
            if expected.is_ok() {
                ok += 1;
            } else {
                err += 1;
            }
        }
        // Beyond the lines: nothing is out.
        assert_eq!(grid.check_line_out(LineIx(grid.lines().len())), Ok(()));
    }
    assert!(ok > 0 && err > 0, "{ok} valid, {err} invalid outages");
}

#[test]
fn a_line_set_out_in_place_is_the_network_and_problem_built_without_it() {
    for grid in cases() {
        let base = Network::from_grid(&grid);
        let mut net = base.clone();
        let mut problem = Problem::new(&base);
        for l in grid.line_ixs() {
            let Ok(out) = without(&grid, l) else { continue };
            let rebuilt = Network::from_grid(&out);
            let old = net.set_line(l, PuLine::of(&grid, l, false), false);
            assert_eq!(old, Some((base.lines[l.0], true)));
            assert_eq!(net, rebuilt, "{} {}", grid.name(), grid.line(l).id);
            // The problem: same pattern, start (islands can split) and equations.
            problem.set_line(l, PuLine::of(&grid, l, false), false).unwrap();
            let fresh = Problem::new(&rebuilt);
            assert_eq!(problem.network(), fresh.network());
            assert_eq!(problem.pattern(), fresh.pattern());
            assert_eq!(problem.layout(), fresh.layout());
            let x = fresh.initial_guess();
            assert_eq!(problem.initial_guess(), x);
            assert_eq!(problem.residual(&x).unwrap(), fresh.residual(&x).unwrap());
            // Back in: the case's own, bit for bit.
            net.set_line(l, PuLine::of(&grid, l, true), true).unwrap();
            assert_eq!(net, base);
            problem.set_line(l, PuLine::of(&grid, l, true), true).unwrap();
            assert_eq!(problem.network(), &base);
            assert_eq!(problem.initial_guess(), Problem::new(&base).initial_guess());
        }
        // Other ends, or a line out with conductance: refused, nothing changed.
        let l = LineIx(0);
        let mut moved = PuLine::of(&grid, l, true);
        std::mem::swap(&mut moved.from, &mut moved.to);
        assert_eq!(net.set_line(l, moved, true), None);
        assert!(problem.set_line(l, moved, true).is_err());
        assert!(problem.set_line(l, PuLine::of(&grid, l, true), false).is_err());
        assert!(problem.set_line(LineIx(grid.lines().len()), moved, true).is_err());
        assert_eq!(net, base);
        assert_eq!(problem.network(), &base);
    }
}

#[test]
fn a_prepared_line_outage_solves_as_the_rebuilt_case() {
    let options = SolveOptions::default();
    let (mut reused, mut refused) = (0, 0);
    for grid in cases() {
        let mut prepared = Prepared::new(&grid, &options);
        prepared.warm_start = false;
        let base_flows = prepared.solve().map(|s| s.flows().clone()).unwrap();
        for l in grid.line_ixs() {
            let rebuilt = without(&grid, l);
            match prepared.take_line_out(l) {
                Ok(true) => reused += 1,
                Ok(false) => panic!("{} is in service", grid.line(l).id),
                Err(e) => {
                    assert_eq!(Err(e), rebuilt.map(|_| ()));
                    refused += 1;
                    continue;
                }
            }
            let out = rebuilt.unwrap();
            // Taken out twice: the second time nothing is done.
            assert_eq!(prepared.take_line_out(l), Ok(false));
            for warm in [false, true] {
                let mut fresh = Prepared::new(&out, &options);
                fresh.warm_start = false;
                prepared.warm_start = false;
                prepared.reset_start();
                if warm {
                    assert!(fresh.start_from(&base_flows));
                    assert!(prepared.start_from(&base_flows));
                }
                let expected = fresh
                    .solve()
                    .map(|s| (s.flows().clone(), s.outcome().clone(), s.report()))
                    .map_err(|f| f.message);
                let got = prepared
                    .solve()
                    .map(|s| (s.flows().clone(), s.outcome().clone(), s.report()))
                    .map_err(|f| f.message);
                assert_eq!(got, expected, "{} {} warm {warm}", grid.name(), grid.line(l).id);
            }
            prepared.put_line_back(l);
            assert_eq!(prepared.problem().network(), &Network::from_grid(&grid));
        }
        // Back in, the case solves as before.
        prepared.reset_start();
        assert_eq!(prepared.solve().map(|s| s.flows().clone()).unwrap(), base_flows);
    }
    assert!(reused > 0 && refused > 0, "{reused} reused, {refused} refused");
}
