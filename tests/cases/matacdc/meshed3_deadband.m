function [baseMVAac, baseMVAdc, pol, busdc, convdc, branchdc] = meshed3_deadband
% A meshed three-terminal grid written by hand: a DC slack at bus 1, a
% voltage-droop converter with a deadband of 0.002 pu at bus 2 and a constant-P
% converter at bus 3, plus a local DC load of 15 MW at bus 3.
baseMVAac = 100;
baseMVAdc = 100;
pol = 2;

busdc = [
  1  1  1   0   1.00  320  1.1  0.9  0
  2  2  1   0   1.00  320  1.1  0.9  0
  3  3  1  15   1.00  320  1.1  0.9  0
];

% columns 21-24: droop (pu voltage per MW), Pdcset (MW, out of the DC grid), Vdcset, dVdcset
convdc = [ ...
  1, 2, 1,    0, 0, 1, 0.0015, 0.121, 0.0887, 0.0001, 0.1643, 345, 1.1, 0.9, 1.1, 1, 1.103, 0.887, 2.885, 4.371, 0.005, 0, 1.0, 0;
  2, 3, 1,    0, 0, 1, 0.0015, 0.121, 0.0887, 0.0001, 0.1643, 345, 1.1, 0.9, 1.1, 1, 1.103, 0.887, 2.885, 4.371, 0.005, ...
        -120, 1.0, 0.002;   % a rectifier set-point: 120 MW into the DC grid
  3, 1, 1,  250, 0, 1, 0.0015, 0.121, 0.0887, 0.0001, 0.1643, 345, 1.1, 0.9, 1.1, 1, 1.103, 0.887, 2.885, 4.371, 0.005, 0, 1.0, 0;
];

branchdc = [
  1  2  0.052  0  0  1000  1000  1000  1
  2  3  0.073  0  0  1000  1000  1000  1
  1  3  .04e0  0  0  1000  1000  1000  1
];
