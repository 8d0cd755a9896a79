function [baseMVAac, baseMVAdc, pol, busdc, convdc, branchdc]= mtdc_droop_cp1252

%dc case 3 nodes    dc power flow data for 3 node system, written in Windows-1252
%   like MatACDC's own case5_stagg_MTDCdroop.m: its citation has an en dash (byte 0x96).
%   J. Beerten, D. Van Hertem, R. Belmans, "VSC MTDC systems with a
%   distributed DC voltage control ñ a power flow approach", in IEEE
%   Powertech2011, Trondheim, Norway, Jun 2011.
%   Other Windows-1252 bytes: ìquotedî, cafÈ, 5Ä, Ö, ±400 kV, undefined Åçèêù.

%% system MVA base
baseMVAac = 100;
baseMVAdc = 100;

%% dc grid topology
pol=2;  % numbers of poles (1=monopolar grid, 2=bipolar grid)

%% bus data: bus 3 has its own voltage band
%   busdc_i busac_i grid    Pdc     Vdc     basekVdc    Vdcmax  Vdcmin  Cdc
busdc = [
    1       2       1       0       1       345         1.1     0.9     0;
    2       3       1       0       1       345         1.1     0.9     0;
    3       5       1       0       1       345         1.05    0.95    0;
];

%% converters (droop, Pdcset, Vdcset as in case5_stagg_MTDCdroop)
%   busdc_i type_dc type_ac P_g   Q_g   Vtar    rtf     xtf     bf     rc      xc     basekVac    Vmmax   Vmmin   Imax    status   LossA LossB  LossCrec LossCinv  droop      Pdcset    Vdcset  dVdcset
convdc = [
    1       3       1       -60    -40    1     0.0015  0.1121  0.0887 0.0001   0.16428  345         1.1     0.9     1.1     1       1.103 0.887  2.885    4.371      0.0050    -58.6274   1.0079   0;
    2       3       2       0       0     1     0.0015  0.1121  0.0887 0.0001   0.16428  345         1.1     0.9     1.1     1       1.103 0.887  2.885    4.371      0.0070     21.9013   1.0000   0;
    3       3       1       35       5    1     0.0015  0.1121  0.0887 0.0001   0.16428  345         1.1     0.9     1.1     1       1.103 0.887  2.885    4.371      0.0050     36.1856   0.9978   0;
];

%% branches
%   fbusdc  tbusdc  r      l        c   rateA   rateB   rateC   status
branchdc = [
    1       2       0.052   0   0    100     100     100     1;
    2       3       0.052   0   0    100     100     100     1;
    1       3       0.073   0   0    100     100     100     1;
];
