
// ---------------------------------------------------------------- the paper's update (game/dynamics.py)
double pose_speed(const double sv) { return sv / DT; }   // v is stored per time step

// paper_step_kernel for one action: theta += yaw; x += fint(v cos(theta) 100); y likewise; the guard is the
// heading window on the integers
bool ego_period(const int a, double &sub[K][NE], int32_t &nq[NQ]) {
    int32_t x = q[0], y = q[1], th = q[2], v = q[3];
    double rv, ro;
    int j;
    for (j = 0; j < K; j++) {
        th = th + YAW[a];
        rv = v / 100.0;
        ro = th / 100.0;
        x = x + fint(rv * cos(ro) * 100.0);
        y = y + fint(rv * sin(ro) * 100.0);
        sub[j][0] = x * 0.01;
        sub[j][1] = y * 0.01;
        sub[j][2] = th * 0.01;
        sub[j][3] = v * 0.01;
    }
    nq[0] = x; nq[1] = y; nq[2] = th; nq[3] = v;
    if (HAS_WINDOW) return abs(th - THETA0) <= WINDOW;
    return true;
}
