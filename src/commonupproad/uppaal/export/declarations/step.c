
// ---------------------------------------------------------------- predicates of one pose
// TimedGame / Predicates.unsafe: offroad and collide of the ego at (x, y, th) at time step T0 + i, the
// opponents at arc lengths os (m)
void check_pose(const int i, const double x, const double y, const double th, double &os[NOPPX],
                bool &fo, bool &fc) {
    double cx[MAXV], cy[MAXV], ox[MAXV], oy[MAXV];
    int o;
    rect_corners(x, y, th, EGO_LEN, EGO_WID, cx, cy);
    fo = !on_road(cx, cy);
    fc = COLLIDE_TABLE;
    for (o = 0; o < NOPP; o++) {
        if (!fc) {
            opp_corners(o, os[o], ox, oy);
            if (PAIRWISE) fc = true;
        }
    }
}

// the current state (time step T0 + t * K)
void now_opponents(double &os[NOPPX]) {
    int o;
    for (o = 0; o < NOPPX; o++) os[o] = 0.0;
    for (o = 0; o < NOPP; o++) os[o] = q[NE + 2 * o] / 100.0;
}

bool offroad_now() {
    double os[NOPPX];
    bool fo = false, fc = false;
    now_opponents(os);
    check_pose(t * K, q[0] * RES[0], q[1] * RES[1], q[POSE_TH] * RES[POSE_TH], os, fo, fc);
    return fo;
}

bool collide_now() {
    double os[NOPPX];
    bool fo = false, fc = false;
    now_opponents(os);
    check_pose(t * K, q[0] * RES[0], q[1] * RES[1], q[POSE_TH] * RES[POSE_TH], os, fo, fc);
    return fc;
}

bool goal_now() {
    return goal_at(T0 + t * K, q[0] * RES[0], q[1] * RES[1], q[POSE_TH] * RES[POSE_TH],
                   pose_speed(q[POSE_V] * RES[POSE_V]));
}

// ---------------------------------------------------------------- the queries' predicates
bool collide() {
    if (t == 0) return collide_now();
    return collided;
}

bool offroad() {
    if (blocked) return true;
    if (t == 0) return offroad_now();
    return off;
}

bool goal() {
    if (t == 0) return goal_now();
    return reached;
}

bool goal_safe() {
    if (t == 0) return goal_now() && !collide_now() && !offroad_now();
    return reached_safe;
}

double dist_goal() {
    return goal_distance(q[0] * RES[0], q[1] * RES[1]);
}

// ---------------------------------------------------------------- guards and the period update
bool can_act(const int a) {
    double sub[K][NE];
    int32_t nq[NQ];
    return ego_period(a, sub, nq);
}

bool any_act() {
    int a;
    for (a = 0; a < NACT; a++) {
        if (can_act(a)) return true;
    }
    return false;
}

// TimedGame.successors for action a and the opponents' choices omove: the period's flags, the successor
void step(const int a) {
    double sub[K][NE], os[K][NOPPX], osj[NOPPX];
    int32_t nq[NQ];
    bool fo, fc, unsafe = false;
    int j, o, i, ts;
    for (j = 0; j < K; j++) {
        for (o = 0; o < NOPPX; o++) os[j][o] = 0.0;
    }
    ego_period(a, sub, nq);
    opp_period(os, nq);
    collided = false; off = false; reached = false; reached_safe = false;
    for (j = 0; j < K; j++) {
        ts = T0 + t * K + j + 1;
        for (o = 0; o < NOPPX; o++) osj[o] = os[j][o];
        fo = false; fc = false;
        check_pose(t * K + j + 1, sub[j][0], sub[j][1], sub[j][POSE_TH], osj, fo, fc);
        if (fo) off = true;
        if (fc) collided = true;
        if (fo || fc) unsafe = true;
        if (goal_at(ts, sub[j][0], sub[j][1], sub[j][POSE_TH], pose_speed(sub[j][POSE_V]))) {
            reached = true;
            if (!unsafe) reached_safe = true;
        }
    }
    for (i = 0; i < NQ; i++) q[i] = nq[i];
    t = t + 1;
}
