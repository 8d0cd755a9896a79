function [baseMVAac, baseMVAdc, pol, busdc, convdc, branchdc] = outages
% Outages, written by hand: the branch 1-3 is out of service (status 0) and
% the converter at bus 3 is out (status 0), so bus 3 keeps only its 30 MW
% DC load. A monopole (pol = 1) with ground return.
baseMVAac = 100;
baseMVAdc = 100;
pol = 1;

busdc = [
  1  1  1   0  1.0  400  1.1  0.9  0;
  2  2  1   0  1.0  400  1.1  0.9  0;
  3  3  1  30  1.0  400  1.1  0.9  0;
  4  0  1   0  1.0  400  1.1  0.9  0;
];

convdc = [
  1  2  1    0  0  1  0.001 0.1 0 0 0.1  380  1.1 0.9 1.1  1  0 0 0 0;
  2  1  1  150  0  1  0.001 0.1 0 0 0.1  380  1.1 0.9 1.1  1  0 0 0 0;
  3  1  1  -90  0  1  0.001 0.1 0 0 0.1  380  1.1 0.9 1.1  0  0 0 0 0;
];

branchdc = [
  1  2  0.015  0  0  600  600  600  1;
  2  3  0.020  0  0  600  600  600  1;
  1  3  0.012  0  0  600  600  600  0;
  2  4  0.010  0  0  600  600  600  1;
  1  2  0.030  0  0  600  600  600  1;
];
