function [baseMVAac, baseMVAdc, pol, busdc, convdc, branchdc] = p2p_link
%P2P_LINK  A point-to-point bipolar link written by hand for hvdcflow's tests:
%   bus 1 is the DC slack (rectifier end), bus 2 a constant-P inverter
%   delivering 200 MW to its AC grid.

%% system MVA base
baseMVAac = 100;
baseMVAdc = 100;

%% number of poles
pol = 2;

%% DC bus data
%  busdc_i busac_i grid   Pdc   Vdc  basekVdc  Vdcmax  Vdcmin  Cdc
busdc = [
    1       1      1      0     1.0   320      1.1     0.9     0;
    2       2      1      0     1.0   320      1.1     0.9     0;
];

%% converters
%  bus type_dc type_ac  P_g  Q_g  Vtar  rtf    xtf   bf    rc     xc    basekVac Vmmax Vmmin Imax status LossA LossB LossCrec LossCinv
convdc = [
    1   2   1   0     0    1.0   0.0015 0.121 0.0887 0.0001 0.1643  345  1.1 0.9 1.1  1  1.103 0.887 2.885 4.371;
    2   1   1   200   20   1.0   0.0015 0.121 0.0887 0.0001 0.1643  345  1.1 0.9 1.1  1  1.103 0.887 2.885 4.371;
];

%% branches
%  fbusdc tbusdc  r      l  c  rateA rateB rateC status
branchdc = [
    1      2      0.052  0  0  1000  1000  1000  1;
];
