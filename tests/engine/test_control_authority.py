"""One holder at a time, page or program; a lease is the holder's only."""

from telemanip.engine.control_authority import ControlAuthority


def test_control_goes_to_one_holder_and_back():
    authority = ControlAuthority()
    page = authority.take("page client 1", "page")
    assert page.granted and page.lease
    refused = authority.take("API client x", "api")
    assert not refused.granted and refused.lease is None and refused.holder == "page client 1"
    assert "page client 1 holds control" in refused.reason
    assert authority.refusal(page.lease) is None and authority.refusal("other") is not None
    assert authority.release("other") is None and authority.holder.name == "page client 1"
    assert authority.release(page.lease).name == "page client 1" and authority.holder is None
    assert "take control first" in authority.refusal(page.lease)


def test_a_page_is_given_its_lease_again_but_a_program_never_gets_anothers():
    authority = ControlAuthority()
    first = authority.take("page client 1", "page")
    assert authority.take("page client 1", "page").lease == first.lease
    authority.release(first.lease)
    program = authority.take("API client same", "api")
    twin = authority.take("API client same", "api")  # another program that chose the same name
    assert program.granted and not twin.granted and twin.lease is None


def test_leases_are_unguessable_and_fresh():
    authority = ControlAuthority()
    leases = set()
    for _ in range(50):
        grant = authority.take("API client x", "api")
        leases.add(grant.lease)
        authority.release(grant.lease)
    assert len(leases) == 50 and all(len(lease) >= 16 for lease in leases)
