function [baseMVA, bus, gen, branch] = case5_stagg_ac
%case 5 nodes: an AC case (MATPOWER case format version 1), as MatACDC's
%   Cases/PowerflowAC/case5_stagg.m: it has no DC part.

%% MATPOWER Case Format : Version 1
%% system MVA base
baseMVA = 100;

%% bus data
%	bus_i	type	Pd	Qd	Gs	Bs	area	Vm      Va	baseKV	zone	Vmax	Vmin
bus = [
	1       3       0	0	0   0   1       1.06	0	345     1       1.1     0.9;
	2       2       20	10	0   0   1       1       0	345     1       1.1     0.9;
	3       1       45	15	0   0   1       1       0	345     1       1.1     0.9;
];

%% generator data
gen = [
	1	0       0	500      -500    1.06	100       1       250     10;
  	2	40      0	300      -300    1      100       1       300     10;
];

%% branch data
branch = [
    1   2   0.02    0.06    0.06    100   100   100     0       0       1;
    2   3   0.06    0.18    0.04    100   100   100     0       0       1;
];

return;
