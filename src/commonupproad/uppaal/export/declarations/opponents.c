
// ---------------------------------------------------------------- opponents
// Opponents.corners (opponents._interpolate + vehicle_corners): the rectangle of opponent o at arc length s0 (m)
void opp_corners(const int o, const double s0, double &cx[MAXV], double &cy[MAXV]) {
    double s = fmin(fmax(s0, 0.0), OPP_ARC[o][OPP_NP[o] - 1]);
    double seg, f = 0.0, x, y;
    int idx = 0, i;
    for (i = 0; i < OPP_NP[o]; i++) {
        if (OPP_ARC[o][i] <= s) idx = i;
    }
    if (idx > OPP_NP[o] - 2) idx = OPP_NP[o] - 2;
    seg = OPP_ARC[o][idx + 1] - OPP_ARC[o][idx];
    if (seg > 0.0) f = (s - OPP_ARC[o][idx]) / seg;
    x = OPP_PX[o][idx] + f * (OPP_PX[o][idx + 1] - OPP_PX[o][idx]);
    y = OPP_PY[o][idx] + f * (OPP_PY[o][idx + 1] - OPP_PY[o][idx]);
    rect_corners(x, y, OPP_TH[o][idx], OPP_DIM[o][0], OPP_DIM[o][1], cx, cy);
}

// opponents._advance: every opponent's arc length (m) at each time step of the period under its
// chosen acceleration omove[o]; the fixed-point successors (cm, cm/s) go to nq, and the last sample
// is the rounded arc length (as Opponents.advance)
void opp_period(double &os[K][NOPPX], int32_t &nq[NQ]) {
    double s, v, a, v1, tstop;
    int o, j;
    for (o = 0; o < NOPP; o++) {
        s = q[NE + 2 * o] / 100.0;
        v = q[NE + 2 * o + 1] / 100.0;
        a = OPP_ACC[omove[o]];
        for (j = 0; j < K; j++) {
            v1 = v + a * DT;
            if (v1 < 0.0) {
                if (a < 0) tstop = v / (-a); else tstop = 0.0;
                s = s + v * tstop + 0.5 * a * tstop * tstop;
                v1 = 0.0;
            } else if (v1 > OPP_DIM[o][2]) {
                v1 = fmax(OPP_DIM[o][2], v);
                s = s + 0.5 * (v + v1) * DT;
            } else {
                s = s + v * DT + 0.5 * a * DT * DT;
            }
            v = v1;
            os[j][o] = s;
        }
        nq[NE + 2 * o] = fint(floor(s * 100.0 + 0.5));
        nq[NE + 2 * o + 1] = fint(floor(v * 100.0 + 0.5));
        os[K - 1][o] = nq[NE + 2 * o] / 100.0;
    }
}

// the engine's move index m (itertools.product order: the last opponent varies fastest) as omove
void set_move(const int m) {
    int r = m, o;
    for (o = NOPP - 1; o >= 0; o--) {
        omove[o] = r % NACC;
        r = r / NACC;
    }
}
