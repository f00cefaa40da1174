"""The pure-Python twin of ``nasch-a``'s rule, written from its definition: ``xi(i, d)`` is the
d-th uniform of vehicle i in the step, ``prm`` the parameters by name."""


def twin(i, v, g, v_lead, g_lead, aux, vmax, prm, xi, n):
    speed = min(v + prm["accel"], g, vmax)
    if speed > 0 and xi(i) < prm["p"]:
        speed -= 1
    return int(speed)
