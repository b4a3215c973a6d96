
// ---------------------------------------------------------------- unicycle (dynamics/unicycle.py)
double pose_speed(const double sv) { return sv; }   // the speed of a real state's speed entry

// numba's complex product and quotient (CPython's _Py_c_prod / _Py_c_quot)
void cmul(const double a, const double b, const double c, const double d, double &re, double &im) {
    double ac = a * c, bd = b * d, ad = a * d, bc = b * c;
    re = ac - bd;
    im = ad + bc;
}

void cdiv(const double ar, const double ai, const double br, const double bi, double &re, double &im) {
    double ratio, denom;
    if (fabs(br) >= fabs(bi)) {
        ratio = bi / br;
        denom = br + bi * ratio;
        re = (ar + ai * ratio) / denom;
        im = (ai - ar * ratio) / denom;
    } else {
        ratio = br / bi;
        denom = br * ratio + bi;
        re = (ar * ratio + ai) / denom;
        im = (ai * ratio - ar) / denom;
    }
}

// unicycle._moments: I1 = int_0^t e^{i w s} ds, I2 = int_0^t s e^{i w s} ds
void moments(const double w, const double t, double &i1r, double &i1i, double &i2r, double &i2i) {
    double wt = w * t;
    double er, ei, ar, ai, br, bi, cr, ci, wr, wi, tr, ti, ur, ui;
    int n;
    if (fabs(wt) >= SERIES_LIMIT) {
        er = cos(wt);
        ei = sin(wt);
        cdiv(er - 1.0, ei - 0.0, 0.0, w, i1r, i1i);
        cmul(t, 0.0, er, ei, ar, ai);
        cdiv(ar, ai, 0.0, w, br, bi);
        cmul(0.0, w, 0.0, w, wr, wi);
        cdiv(er - 1.0, ei - 0.0, wr, wi, cr, ci);
        i2r = br - cr;
        i2i = bi - ci;
        return;
    }
    i1r = 0.0; i1i = 0.0; i2r = 0.0; i2i = 0.0;
    tr = 1.0; ti = 0.0;
    for (n = 0; n < SERIES_TERMS; n++) {
        cmul(tr, ti, t, 0.0, ar, ai);
        cdiv(ar, ai, n + 1.0, 0.0, br, bi);
        i1r = i1r + br; i1i = i1i + bi;
        cmul(ar, ai, t, 0.0, cr, ci);
        cdiv(cr, ci, n + 2.0, 0.0, br, bi);
        i2r = i2r + br; i2i = i2i + bi;
        cmul(tr, ti, 0.0, wt, ur, ui);
        cdiv(ur, ui, n + 1.0, 0.0, tr, ti);
    }
}

// UnicycleDynamics.step for one action: the exact flow at (j + 1) DT from the period's start; guards:
// end speed in [0, V_MAX], |omega| <= min(v_start, v_end) * YAW_PER_SPEED + 1e-12, the heading window
bool ego_period(const int a, double &sub[K][NE], int32_t &nq[NQ]) {
    double acc = INPUT[a][0], w = INPUT[a][1];
    double x = q[0] * RES[0], y = q[1] * RES[1], th = q[2] * RES[2], v = q[3] * RES[3];
    double i1r, i1i, i2r, i2i, pr, pim, dr, di, tt, v1, dh;
    bool ok = true;
    int j, i;
    for (j = 0; j < K; j++) {
        tt = (j + 1) * DT;
        moments(w, tt, i1r, i1i, i2r, i2i);
        pr = v * i1r + acc * i2r;
        pim = v * i1i + acc * i2i;
        cmul(cos(th), sin(th), pr, pim, dr, di);
        sub[j][0] = x + dr;
        sub[j][1] = y + di;
        sub[j][2] = th + w * tt;
        sub[j][3] = v + acc * tt;
    }
    v1 = sub[K - 1][3];
    if (!(v1 >= 0.0 && v1 <= V_MAX)) ok = false;
    if (!(fabs(w) <= fmin(v, v1) * YAW_PER_SPEED + 1e-12)) ok = false;
    if (HAS_WINDOW) {
        dh = sub[K - 1][2] - HEADING0;
        if (!(fabs(atan2(sin(dh), cos(dh))) <= HEADING_LIM)) ok = false;
    }
    for (i = 0; i < NE; i++) {
        nq[i] = fint(floor(sub[K - 1][i] / RES[i] + 0.5));
        sub[K - 1][i] = nq[i] * RES[i];
    }
    return ok;
}
