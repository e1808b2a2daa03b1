# The paper's whole EMU (Lewandowski et al. 2022, section III): four modules, Bo'2'2'2'Bo', 172 t, the two end
# bogies driven, four 500 kW motors, r = 0.42 m.  The parameter file is per drive axle (m = 43 t); the body is
# 4 x 43 t = 172 t.  Axle positions (assumed, the paper gives none): Bo' bogie wheelbase 2.5 m, 68 m between
# the two driven bogies' leading axles (a four-car EMU of ~75 m, e.g. PESA/Newag class units).
# The rail has the paper's adhesion (T0 = 22 kN, quasi-static threshold 21.6 kN·m at the axle) except a wet
# patch from 20 m to 200 m with 0.6 of it (T0 = 13.2 kN, T01 = 7.92 kN; threshold ~12.9 kN·m).  The driver
# demands 16 kN·m per axle from 1 m/s: held on the dry rail, above the patch's limit.  Each axle meets the
# patch at its own time (x(t) = 20 m + its position): it slips at once, because its |T| (~18.5 kN) is above
# the patch's T0 (railgrip_core.model.plant: a change of adhesion under an adhering axle above the new T0 is an onset).
# The 500 kW limit (axle torque <= P/omega) does not bite below ~12.5 m/s; the drive lags by 20 ms.
parameters: ../emu_bo2222bo.yaml
duration: 16.0                # [s]
physics_rate: 10000.0         # [Hz]
publish_rate: 500.0           # [Hz]; 500 keeps bags/emu_full_wet_patch.mcap (16 s, 4 axles) at ~6.5 MB
initial_state: {vehicle_speed: 1.0, wheel_speed: 2.380952380952381, tangential_force: 0.0}   # omega = v / r
vehicle:
  mass: 172000.0              # [kg]
  axles: [{position: 0.0}, {position: 2.5}, {position: 68.0}, {position: 70.5}]   # [m] behind the leading axle
drive: {time_constant: 0.02, max_power: 500000.0}   # [s], [W] per axle
track:
  - {from: 20.0, to: 200.0, factor: 0.6}            # wet patch [m]
torque: [[0.0, 0.0], [0.5, 16000.0], [16.0, 16000.0]]   # demand per axle [s, N·m]
