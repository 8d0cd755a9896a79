function [baseMVAac, baseMVAdc, pol, busdc, convdc, branchdc] = two_grids
% Two separate DC grids in one file, written by hand: grid 1 is a
% +-150 kV link (buses 1-2), grid 2 a +-300 kV three-terminal grid (buses 3-5).
baseMVAac = 100;
baseMVAdc = 100;
pol = 2;

busdc = [
  1  1  1   0    1.0   150  1.1  0.9  0;
  2  2  1   0    1.0   150  1.1  0.9  0;
  3  3  2   0    1.02  300  1.1  0.9  0;
  4  4  2   0    1.0   300  1.1  0.9  0;
  5  5  2  40    1.0   300  1.1  0.9  0;
];

convdc = [
  1  2  1    0   0  1  0.001 0.1 0 0 0.1  220  1.1 0.9 1.1  1  0 0 0 0;
  2  1  1   80   0  1  0.001 0.1 0 0 0.1  220  1.1 0.9 1.1  1  0 0 0 0;
  3  2  1    0   0  1  0.001 0.1 0 0 0.1  380  1.1 0.9 1.1  1  0 0 0 0;
  4  1  1 -300   0  1  0.001 0.1 0 0 0.1  380  1.1 0.9 1.1  1  0 0 0 0;
  5  1  1  350   0  1  0.001 0.1 0 0 0.1  380  1.1 0.9 1.1  1  0 0 0 0;
];

branchdc = [
  1  2  0.11   0  0   300  300  300  1;
  3  4  0.021  0  0  1200 1200 1200  1;
  4  5  0.034  0  0  1200 1200 1200  1;
  3  5  0.027  0  0     0    0    0  1;
];
