within;
model SprayerRobot
  "Differential-drive pesticide-spraying robot (Mekonen, Salau et al. 2024, corrected), in the physical form of
   the paper's eqs. 1-8, 10-12 and 23: the load torques are unknowns and der(v) stands in the chassis balance"
  // Motor data: the paper's Table 1
  parameter Real R_a = 4.0 "armature resistance [Ohm] (paper Table 1)";
  parameter Real L_a = 0.024 "armature inductance [H] (paper Table 1)";
  parameter Real K_b = 0.1 "back-emf and torque constant [V.s/rad] (paper Table 1)";
  parameter Real R_z = 0.4 "common supply resistance [Ohm] (paper Table 1)";
  parameter Real U_0 = 24.0 "supply voltage [V] (paper Table 1)";
  parameter Real J_m = 0.0025 "rotor inertia [kg.m2] (paper Table 1)";
  parameter Real K_r = 5e-5 "shaft viscous friction [N.m.s/rad] (paper Table 1)";
  parameter Real P_G = 25.0 "gear ratio [1] (paper Table 1)";
  // Chassis: ASSUMED (the paper gives none), as in models/parameters.py
  parameter Real r_w = 0.17 "wheel radius [m] (ASSUMED)";
  parameter Real m_b = 30.0 "body mass [kg] (ASSUMED)";
  parameter Real m_h0 = 10.0 "initial herbicide mass [kg] (ASSUMED)";
  parameter Real J_B = 3.0 "yaw inertia [kg.m2] (ASSUMED)";
  parameter Real L_L = 0.25 "left half-track [m] (ASSUMED)";
  parameter Real L_R = 0.25 "right half-track [m] (ASSUMED)";
  parameter Real K_v = 20.0 "linear resistance [N.s/m] (ASSUMED)";
  parameter Real K_w = 1.5 "yaw resistance [N.m.s/rad] (ASSUMED)";
  parameter Real rho = 1000.0 "spray density [kg/m3] (ASSUMED)";
  parameter Real A_pipe = 1e-5 "pipe cross-section [m2] (ASSUMED)";
  parameter Real v_flow = 5.0 "flow speed in the pipe [m/s] (ASSUMED)";
  parameter Real r_G = r_w / P_G "wheel radius over gear ratio [m]";
  parameter Real D = L_L + L_R "track [m]";
  // Initial state (all parameters, so that a run can start where another ended)
  parameter Real i_L0 = 0.0, i_R0 = 0.0, omega_L0 = 0.0, omega_R0 = 0.0;
  parameter Real x0 = 0.0, y0 = 0.0, alpha0 = 0.0;
  parameter Real m_hstart = m_h0 "herbicide mass at the start of this run [kg]";
  // Inputs
  input Real u_L "left duty [1], saturated to [-1, 1]";
  input Real u_R "right duty [1], saturated to [-1, 1]";
  input Real F_d "disturbance force along the heading [N]";
  input Real T_d "disturbance yaw torque [N.m]";
  input Real spray "spray valve command [1], saturated to [0, 1]";
  // States
  Real i_L(start = i_L0, fixed = true) "left motor current [A]";
  Real i_R(start = i_R0, fixed = true) "right motor current [A]";
  Real omega_L(start = omega_L0, fixed = true) "left motor-shaft speed [rad/s]";
  Real omega_R(start = omega_R0, fixed = true) "right motor-shaft speed [rad/s]";
  Real x(start = x0, fixed = true) "position x of point B [m]";
  Real y(start = y0, fixed = true) "position y of point B [m]";
  Real alpha(start = alpha0, fixed = true) "heading [rad]";
  Real m_h(start = m_hstart, fixed = true) "herbicide mass [kg]";
  // Unknowns of the physical form
  Real M_L "load torque of the left wheel on its motor shaft [N.m]";
  Real M_R "load torque of the right wheel on its motor shaft [N.m]";
  Real v "linear velocity of point B [m/s]";
  Real omega_B "angular velocity of the chassis [rad/s]";
  Real m "total mass [kg]";
equation
  // eqs. 1-2: armatures fed from one source through R_z
  L_a * der(i_L) = U_0 * min(max(u_L, -1.0), 1.0) - R_a * i_L - R_z * (i_L + i_R) - K_b * omega_L;
  L_a * der(i_R) = U_0 * min(max(u_R, -1.0), 1.0) - R_a * i_R - R_z * (i_L + i_R) - K_b * omega_R;
  // eqs. 3-4: motor shafts, with the load torques M_L, M_R as unknowns
  J_m * der(omega_L) + K_r * omega_L + M_L = K_b * i_L;
  J_m * der(omega_R) + K_r * omega_R + M_R = K_b * i_R;
  // eqs. 5-6: the chassis balances of force and yaw torque, with the disturbances
  M_L + M_R = r_G * (m * der(v) + K_v * v - F_d);
  -M_L * L_L + M_R * L_R = r_G * (J_B * der(omega_B) + K_w * omega_B - T_d);
  // eqs. 7-8: rolling without slip
  v = r_G * (L_R * omega_L + L_L * omega_R) / D;
  omega_B = r_G * (omega_R - omega_L) / D;
  // eqs. 10-12: kinematics
  der(x) = v * cos(alpha);
  der(y) = v * sin(alpha);
  der(alpha) = omega_B;
  // eq. 23: the tank drains while spraying, never below empty
  der(m_h) = if m_h > 0.0 then -rho * A_pipe * v_flow * min(max(spray, 0.0), 1.0) else 0.0;
  m = m_b + m_h;
end SprayerRobot;
