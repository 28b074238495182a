"""Host estimators, pure numpy (conventions as host/samples.py: e = ECEF, b = body x fwd/y right/
z down, n = NED for display; ``mat_ab`` maps b to a; SI units).

compass (heading, iron calibration, WMM declination), airdata (ISA altitude, reference pressure,
airspeed), ahrs (complementary attitude for the display), ins (ECEF strapdown), ekf (15 + 1
baro-bias error-state core), model (the filter's EstimationModel + TOML profiles), smoother
(RTS over the navigator history), pvt (pseudorange WLS + DOP). ``host.navigator.Navigator`` runs them.
"""
