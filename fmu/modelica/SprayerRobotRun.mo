within;
model SprayerRobotRun
  "SprayerRobot with its inputs bound to parameters: one segment of constant inputs (rumoca 0.10 simulates
   constant inputs only; a run that starts where another ended sets robot.i_L0 ... robot.m_hstart)"
  parameter Real uL = 0.0 "left duty [1]";
  parameter Real uR = 0.0 "right duty [1]";
  parameter Real Fd = 0.0 "disturbance force [N]";
  parameter Real Td = 0.0 "disturbance torque [N.m]";
  parameter Real sp = 0.0 "spray valve command [1]";
  SprayerRobot robot(u_L = uL, u_R = uR, F_d = Fd, T_d = Td, spray = sp);
end SprayerRobotRun;
