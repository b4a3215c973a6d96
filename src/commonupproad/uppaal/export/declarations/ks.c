
// ---------------------------------------------------------------- CommonRoad KS (dynamics/ks.py)
double pose_speed(const double sv) { return sv; }   // the speed of a real state's speed entry

// steering_constraints
double ks_steering_rate(const double d, const double vd) {
    if ((d <= KS_STEER_MIN && vd <= 0.0) || (d >= KS_STEER_MAX && vd >= 0.0)) return 0.0;
    if (vd <= KS_RATE_MIN) return KS_RATE_MIN;
    if (vd >= KS_RATE_MAX) return KS_RATE_MAX;
    return vd;
}

// acceleration_constraints
double ks_acceleration(const double v, const double a) {
    double pos_limit;
    if (v > KS_V_SWITCH) pos_limit = KS_A_MAX * KS_V_SWITCH / v; else pos_limit = KS_A_MAX;
    if ((v <= KS_V_MIN && a <= 0.0) || (v >= KS_V_MAX && a >= 0.0)) return 0.0;
    if (a <= -KS_A_MAX) return -KS_A_MAX;
    if (a >= pos_limit) return pos_limit;
    return a;
}

// ks._rk4_step: one classic RK4 step of length h (rear-axle reference point)
void ks_rk4(double &x, double &y, double &d, double &v, double &p, const double vd, const double a, const double h) {
    double hh = 0.5 * h, h6;
    double k1d, k1v, k1x, k1y, k1p, d2, v2, p2, k2d, k2v, k2x, k2y, tan2, k2p;
    double d3, v3, p3, k3d, k3v, k3x, k3y, tan3, k3p, d4, v4, p4, k4d, k4v, k4x, k4y, k4p;
    k1d = ks_steering_rate(d, vd);
    k1v = ks_acceleration(v, a);
    k1x = v * cos(p);
    k1y = v * sin(p);
    k1p = v / KS_LWB * tan(d);
    d2 = d + hh * k1d;
    v2 = v + hh * k1v;
    p2 = p + hh * k1p;
    k2d = ks_steering_rate(d2, vd);
    k2v = ks_acceleration(v2, a);
    k2x = v2 * cos(p2);
    k2y = v2 * sin(p2);
    tan2 = tan(d2);
    k2p = v2 / KS_LWB * tan2;
    d3 = d + hh * k2d;
    v3 = v + hh * k2v;
    p3 = p + hh * k2p;
    k3d = ks_steering_rate(d3, vd);
    k3v = ks_acceleration(v3, a);
    k3x = v3 * cos(p3);
    k3y = v3 * sin(p3);
    if (d3 == d2) tan3 = tan2; else tan3 = tan(d3);
    k3p = v3 / KS_LWB * tan3;
    d4 = d + h * k3d;
    v4 = v + h * k3v;
    p4 = p + h * k3p;
    k4d = ks_steering_rate(d4, vd);
    k4v = ks_acceleration(v4, a);
    k4x = v4 * cos(p4);
    k4y = v4 * sin(p4);
    k4p = v4 / KS_LWB * tan(d4);
    h6 = h / 6.0;
    x = x + h6 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
    y = y + h6 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y);
    d = d + h6 * (k1d + 2.0 * k2d + 2.0 * k3d + k4d);
    v = v + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    p = p + h6 * (k1p + 2.0 * k2p + 2.0 * k3p + k4p);
}

// KSDynamics.step for one action: state [x, y, delta, v, psi] with (x, y) the centre; the ODE moves
// the rear axle, KS_B behind it; guards: speed >= -1e-9 at every sample, <= V_MAX at the end, and the
// friction circle a^2 + (v^2 tan(delta) / l)^2 <= a_max^2 at every sample
bool ego_period(const int a, double &sub[K][NE], int32_t &nq[NQ]) {
    double vd = INPUT[a][0], acc = INPUT[a][1];
    double h = DT / KS_SUBSTEPS;
    double x = q[0] * RES[0], y = q[1] * RES[1], d = q[2] * RES[2], v = q[3] * RES[3], p = q[4] * RES[4];
    double lat;
    bool ok = true;
    int j, r, i;
    x = x - KS_B * cos(p);
    y = y - KS_B * sin(p);
    for (j = 0; j < K; j++) {
        for (r = 0; r < KS_SUBSTEPS; r++) ks_rk4(x, y, d, v, p, vd, acc, h);
        sub[j][0] = x + KS_B * cos(p);
        sub[j][1] = y + KS_B * sin(p);
        sub[j][2] = d;
        sub[j][3] = v;
        sub[j][4] = p;
        lat = v * v * tan(d) / KS_LWB;
        if (!(v >= -1e-9)) ok = false;
        if (!(acc * acc + lat * lat <= A_MAX2)) ok = false;
    }
    if (!(sub[K - 1][3] <= V_MAX)) ok = false;
    for (i = 0; i < NE; i++) {
        nq[i] = fint(floor(sub[K - 1][i] / RES[i] + 0.5));
        sub[K - 1][i] = nq[i] * RES[i];
    }
    return ok;
}
